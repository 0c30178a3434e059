// One long-lived thread that runs submitted tasks in order: the pipeline's
// stages (loading frame i + 1, the frontend one frame ahead, the right
// image's features) hand it a task a frame. std::async starts and ends a
// thread for every task, and a new thread may land on another jemalloc
// arena, whose pages are not mapped yet: on 51 KITTI 06 frames that was
// 113k page faults against 31k with one worker per stage (`perf stat -e
// page-faults`), and 62 against 44 ms a frame.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <thread>
#include <type_traits>
#include <utility>

namespace rsslam {

class WorkerThread {
 public:
  WorkerThread() : thread_([this] { Loop(); }) {}
  // Runs the tasks already submitted, then joins.
  ~WorkerThread() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }
  WorkerThread(const WorkerThread&) = delete;
  WorkerThread& operator=(const WorkerThread&) = delete;

  // The task's result (or its exception) through the future, as std::async.
  template <typename F>
  std::future<std::invoke_result_t<F>> Submit(F task) {
    using R = std::invoke_result_t<F>;
    auto packaged = std::make_shared<std::packaged_task<R()>>(std::move(task));
    std::future<R> result = packaged->get_future();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      tasks_.emplace_back([packaged] { (*packaged)(); });
    }
    wake_.notify_one();
    return result;
  }

 private:
  void Loop() {
    while (true) {
      std::function<void()> task;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [this] { return stop_ || !tasks_.empty(); });
        if (tasks_.empty()) return;  // stop_, and nothing left
        task = std::move(tasks_.front());
        tasks_.pop_front();
      }
      task();  // a packaged_task: exceptions go to its future
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> tasks_;
  bool stop_ = false;
  std::thread thread_;  // last: starts after the members it uses exist
};

}  // namespace rsslam
