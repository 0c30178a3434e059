// Errors for bad input (STYLE.md rule 7): a reader or config loader throws an
// InputError naming the file, the line (0 when not known) and what was
// expected. Library code never calls exit; the CLI turns this into one
// message and a non-zero exit status.
#pragma once

#include <stdexcept>
#include <string>

namespace rsslam {

class InputError : public std::runtime_error {
 public:
  InputError(std::string file, int line, std::string what);

  const std::string& file() const { return file_; }
  int line() const { return line_; }
  // The message alone, without "file:line: ".
  const std::string& detail() const { return detail_; }

 private:
  std::string file_;
  int line_;
  std::string detail_;
};

}  // namespace rsslam
