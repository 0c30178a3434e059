seed: 3
camera: {fx: 300, fy: 300, width: 320, height: 240, rate: 30}
rgbd: {sigma_0: 0.001, k: 0.002, min_depth: 0.2, max_depth: 6}
sensor: rgbd
render: {near_clip: 0.05, background: 40, mipmaps: false}
frames: 20
clearance: 0.1
texture: {kind: blobs, scale: 0.3, contrast: 0.8, seed_offset: 2, texel_size: 0.01, max_atlas_side: 1024}
planes:
  - {center: [0, 3, 1], normal: [0, -1, 0], extent: [6, 3], up: [0, 0, 1]}
  - corners: [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]]
    texture: {kind: noise}
boxes:
  - {center: [2, 0, 0.5], size: [1, 1, 1], yaw_deg: 30, faces: outside}
trajectory: {profile: static, duration: 2, static_jitter: 0.001, start: [0, 0, 1]}
imu: {rate: 100, gyro_noise_density: 1e-4, initial_gyro_bias: [0, 0, 0.01], gravity: [0, 0, -9.81], T_b_c: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], seed: 5}
