#include "rsslam/experiments/run_outputs.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>

#include "rsslam/experiments/version.h"

namespace rsslam {

namespace fs = std::filesystem;

namespace {

volatile std::sig_atomic_t g_interrupted = 0;

// Handlers are process-wide: installed by the first RunOutputs that asks,
// restored when the last one goes.
std::mutex g_signal_mutex;
int g_signal_users = 0;
struct sigaction g_previous_int;
struct sigaction g_previous_term;

// Holds the first signal's number (-1: RequestInterrupt).
extern "C" void OnInterruptSignal(int signal_number) {
  if (g_interrupted == signal_number) {
    // The same signal again: the user insists; die the default way. A
    // different one (a sweep forwarding SIGTERM after the terminal's SIGINT
    // reached everyone) changes nothing.
    std::signal(signal_number, SIG_DFL);
    std::raise(signal_number);
    return;
  }
  if (g_interrupted == 0) g_interrupted = signal_number;
}

void InstallSignalHandlers() {
  std::lock_guard<std::mutex> lock(g_signal_mutex);
  if (g_signal_users++ > 0) return;
  struct sigaction action;
  std::memset(&action, 0, sizeof(action));
  action.sa_handler = OnInterruptSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, &g_previous_int);
  sigaction(SIGTERM, &action, &g_previous_term);
}

void RestoreSignalHandlers() {
  std::lock_guard<std::mutex> lock(g_signal_mutex);
  if (--g_signal_users > 0) return;
  sigaction(SIGINT, &g_previous_int, nullptr);
  sigaction(SIGTERM, &g_previous_term, nullptr);
}

[[noreturn]] void FailIo(const std::string& what, const std::string& path) {
  throw std::runtime_error(what + " " + path + ": " + std::strerror(errno));
}

void WriteAll(int fd, const std::string& data, const std::string& path) {
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      FailIo("cannot write", path);
    }
    done += static_cast<size_t>(n);
  }
}

std::string HostName() {
  char name[256] = {0};
  if (gethostname(name, sizeof(name) - 1) != 0) return "unknown";
  return name;
}

}  // namespace

const char* ToString(RunStatus status) {
  switch (status) {
    case RunStatus::kRunning: return "running";
    case RunStatus::kFinished: return "finished";
    case RunStatus::kInterrupted: return "interrupted";
    case RunStatus::kFailed: return "failed";
  }
  return "?";
}

RunStatus RunStatusFromString(const std::string& name) {
  for (const RunStatus s : {RunStatus::kRunning, RunStatus::kFinished, RunStatus::kInterrupted,
                            RunStatus::kFailed})
    if (name == ToString(s)) return s;
  throw std::invalid_argument("unknown run status '" + name +
                              "'; known: running, finished, interrupted, failed");
}

void WriteFileAtomically(const std::string& path, const std::string& contents) {
  const std::string tmp = path + "." + std::to_string(::getpid()) + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) FailIo("cannot create", tmp);
  try {
    WriteAll(fd, contents, tmp);
    if (::fsync(fd) != 0) FailIo("cannot sync", tmp);
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (::close(fd) != 0) FailIo("cannot close", tmp);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int saved = errno;
    ::unlink(tmp.c_str());
    errno = saved;
    FailIo("cannot rename " + tmp + " to", path);
  }
}

std::optional<RunStatus> ReadRunStatus(const std::string& dir) {
  try {
    const Json manifest = ReadJsonFile((fs::path(dir) / "manifest.json").string());
    const Json* status = manifest.Find("status");
    if (status == nullptr || !status->is_string()) return std::nullopt;
    return RunStatusFromString(status->AsString());
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

double PeakRssMb() {
  struct rusage usage;
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux: KiB
}

double ProcessCpuMs() {
  struct rusage usage;
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  auto ms = [](const timeval& t) { return t.tv_sec * 1e3 + t.tv_usec * 1e-3; };
  return ms(usage.ru_utime) + ms(usage.ru_stime);
}

double CurrentRssMb() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  if (!(statm >> pages >> resident)) return 0;
  return resident * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

std::string UtcTimestamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t seconds = std::chrono::system_clock::to_time_t(now);
  const auto millis = std::chrono::duration_cast<std::chrono::milliseconds>(
                          now.time_since_epoch()).count() % 1000;
  std::tm utc;
  gmtime_r(&seconds, &utc);
  char buffer[40];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%S", &utc);
  char out[48];
  std::snprintf(out, sizeof(out), "%s.%03dZ", buffer, static_cast<int>(millis));
  return out;
}

// --- CsvRow ------------------------------------------------------------------

std::string CsvEscape(const std::string& cell) {
  if (cell.find_first_of(",\"\n\r") == std::string::npos) return cell;
  std::string out = "\"";
  for (const char c : cell) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

CsvRow& CsvRow::Add(const std::string& column, double value) {
  columns_.push_back(column);
  cells_.push_back(FormatDouble(value));
  return *this;
}

CsvRow& CsvRow::AddInteger(const std::string& column, long long value) {
  columns_.push_back(column);
  cells_.push_back(std::to_string(value));
  return *this;
}

CsvRow& CsvRow::Add(const std::string& column, unsigned long value) {
  columns_.push_back(column);
  cells_.push_back(std::to_string(value));
  return *this;
}

CsvRow& CsvRow::Add(const std::string& column, unsigned long long value) {
  columns_.push_back(column);
  cells_.push_back(std::to_string(value));
  return *this;
}

CsvRow& CsvRow::Add(const std::string& column, const std::string& value) {
  columns_.push_back(column);
  cells_.push_back(CsvEscape(value));
  return *this;
}

CsvRow& CsvRow::Append(const CsvRow& other) {
  columns_.insert(columns_.end(), other.columns_.begin(), other.columns_.end());
  cells_.insert(cells_.end(), other.cells_.begin(), other.cells_.end());
  return *this;
}

// --- RunOutputs --------------------------------------------------------------

RunOutputs::RunOutputs(std::string dir, RunOutputsOptions options)
    : dir_(std::move(dir)), options_(std::move(options)), start_time_(UtcTimestamp()) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec || !fs::is_directory(dir_))
    throw std::runtime_error("cannot create the output folder " + dir_ + ": " + ec.message());
  WriteFileAtomically(Path("config.yaml"), options_.config_yaml);
  // steps.csv of an earlier attempt would mix two runs: start it afresh.
  steps_.Open(Path("steps.csv"));
  ::unlink(Path("timings.csv").c_str());
  ::unlink(Path("metrics.json").c_str());  // belongs to the earlier attempt
  WriteManifest();
  if (options_.handle_signals) signals_.emplace();
}

RunOutputs::~RunOutputs() {
  if (!finished_) {
    try {
      Finish(RunStatus::kFailed, "the run ended without finishing (an exception?)");
    } catch (...) {
      // A destructor must not throw; the manifest stays "running".
    }
  }
}

InterruptHandlerScope::InterruptHandlerScope() { InstallSignalHandlers(); }
InterruptHandlerScope::~InterruptHandlerScope() { RestoreSignalHandlers(); }

std::string RunOutputs::Path(const std::string& name) const {
  return (fs::path(dir_) / name).string();
}

CsvFile::~CsvFile() {
  if (fd_ >= 0) ::close(fd_);
}

void CsvFile::Open(const std::string& path) {
  Close();
  path_ = path;
  rows_ = 0;
  columns_.clear();
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) FailIo("cannot create", path);
}

void CsvFile::Append(const CsvRow& row) {
  if (fd_ < 0) throw std::logic_error("CsvFile::Append: " + path_ + " is not open");
  std::string text;
  if (columns_.empty()) {
    if (row.columns().empty()) throw std::logic_error(path_ + ": a row without columns");
    columns_ = row.columns();
    for (size_t i = 0; i < columns_.size(); ++i) text += (i ? "," : "") + CsvEscape(columns_[i]);
    text += '\n';
  } else if (row.columns() != columns_) {
    std::string got;
    for (const auto& c : row.columns()) got += (got.empty() ? "" : ",") + c;
    throw std::logic_error(path_ + ": row " + std::to_string(rows_ + 1) + " has columns " + got +
                           ", not those of the header");
  }
  for (size_t i = 0; i < row.cells().size(); ++i) text += (i ? "," : "") + row.cells()[i];
  text += '\n';
  // One write a row: a killed process leaves whole rows (the kernel holds
  // them once write returns; no user-space buffer to lose).
  WriteAll(fd_, text, path_);
  ++rows_;
}

void CsvFile::Close() {
  if (fd_ < 0) return;
  ::fsync(fd_);
  ::close(fd_);
  fd_ = -1;
}

void RunOutputs::AppendStep(const CsvRow& row, const CsvRow& timings) {
  steps_.Append(row);
  if (!timings.columns().empty()) {
    if (!timings_.is_open()) timings_.Open(Path("timings.csv"));
    timings_.Append(timings);
  }
  ++frames_done_;
  if (options_.manifest_interval_s > 0 &&
      clock_.Seconds() - last_manifest_s_ >= options_.manifest_interval_s)
    WriteManifest();
}

void RunOutputs::SetFramesDone(size_t frames) { frames_done_ = frames; }

void RunOutputs::WriteMetrics(const Json& metrics) {
  WriteFileAtomically(Path("metrics.json"), metrics.Dump(2) + "\n");
}

void RunOutputs::WriteTrajectory(const std::string& name, const Trajectory& trajectory,
                                 TrajectoryFormat format) {
  rsslam::WriteTrajectory(Path(name), trajectory, format);
}

void RunOutputs::WriteText(const std::string& name, const std::string& contents) {
  WriteFileAtomically(Path(name), contents);
}

void RunOutputs::SetManifestField(const std::string& key, Json value) {
  for (auto& member : extra_) {
    if (member.first == key) {
      member.second = std::move(value);
      return;
    }
  }
  extra_.emplace_back(key, std::move(value));
}

bool RunOutputs::Interrupted() { return g_interrupted != 0; }
void RunOutputs::RequestInterrupt() { g_interrupted = -1; }
void RunOutputs::ClearInterrupt() { g_interrupted = 0; }

Json RunOutputs::Manifest() const {
  const BuildInfo build = GetBuildInfo();
  Json manifest = Json::Object();
  manifest.Set("status", ToString(status_));
  manifest.Set("frames_done", frames_done_);
  if (!message_.empty()) manifest.Set("message", message_);
  manifest.Set("start_time", start_time_);
  manifest.Set("end_time", end_time_.empty() ? Json() : Json(end_time_));
  manifest.Set("elapsed_s", clock_.Seconds());
  manifest.Set("version", build.version);
  manifest.Set("git_revision", build.git_revision);
  manifest.Set("build_type", build.build_type);
  Json dependencies = Json::Object();
  for (const auto& [name, version] : build.dependencies) dependencies.Set(name, version);
  manifest.Set("dependencies", std::move(dependencies));
  manifest.Set("host", HostName());
  manifest.Set("pid", static_cast<long>(::getpid()));
  Json command = Json::Array();
  for (const auto& arg : options_.command_line) command.Append(arg);
  manifest.Set("command_line", std::move(command));
  manifest.Set("config", "config.yaml");
  for (const auto& [key, value] : extra_) manifest.Set(key, value);
  return manifest;
}

void RunOutputs::WriteManifest() {
  WriteFileAtomically(Path("manifest.json"), Manifest().Dump(2) + "\n");
  last_manifest_s_ = clock_.Seconds();
}

void RunOutputs::Finish(RunStatus status, const std::string& message) {
  if (finished_) return;
  finished_ = true;
  status_ = status;
  message_ = message;
  end_time_ = UtcTimestamp();
  steps_.Close();
  timings_.Close();
  WriteManifest();
}

}  // namespace rsslam
