#include "rsslam/core/errors.h"

namespace rsslam {
namespace {
std::string Format(const std::string& file, int line, const std::string& what) {
  std::string out = file.empty() ? std::string("<input>") : file;
  if (line > 0) out += ":" + std::to_string(line);
  return out + ": " + what;
}
}  // namespace

InputError::InputError(std::string file, int line, std::string what)
    : std::runtime_error(Format(file, line, what)),
      file_(std::move(file)),
      line_(line),
      detail_(std::move(what)) {}

}  // namespace rsslam
