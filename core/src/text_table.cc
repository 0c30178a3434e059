#include "rsslam/core/text_table.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>

#include "rsslam/core/errors.h"

namespace rsslam {
namespace {

std::vector<std::string> Split(const std::string& line, const std::string& separators) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && separators.find(line[i]) != std::string::npos) ++i;
    if (i >= line.size()) break;
    size_t j = i;
    while (j < line.size() && separators.find(line[j]) == std::string::npos) ++j;
    out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

std::string ExpectedColumns(const TextTableOptions& o) {
  std::string s;
  if (o.min_columns > 0 && o.max_columns > 0) {
    s = o.min_columns == o.max_columns
            ? std::to_string(o.min_columns)
            : std::to_string(o.min_columns) + " to " + std::to_string(o.max_columns);
  } else {
    s = std::to_string(o.columns);
  }
  s += " columns";
  if (!o.column_names.empty()) s += " (" + o.column_names + ")";
  return s;
}

}  // namespace

double ParseFiniteDouble(const std::string& text, const std::string& file, int line,
                         const std::string& what) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(begin, &end);
  if (end == begin || *end != '\0') {
    throw InputError(file, line, "expected a number for " + what + ", got '" + text + "'");
  }
  if (!std::isfinite(value) || errno == ERANGE) {
    throw InputError(file, line, "expected a finite number for " + what + ", got '" + text + "'");
  }
  return value;
}

std::vector<TextRow> ReadTextTable(const std::string& path, const TextTableOptions& options) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open file");
  std::vector<TextRow> rows;
  std::string line;
  int line_no = 0;
  const bool ranged = options.min_columns > 0 && options.max_columns > 0;
  int fixed = options.columns;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    if (!options.comment_prefix.empty() &&
        line.compare(first, options.comment_prefix.size(), options.comment_prefix) == 0) {
      continue;
    }
    const std::vector<std::string> fields = Split(line, options.separators);
    const int n = static_cast<int>(fields.size());
    if (ranged) {
      if (n < options.min_columns || n > options.max_columns) {
        throw InputError(path, line_no, "expected " + ExpectedColumns(options) + ", found " +
                                            std::to_string(n));
      }
    } else {
      if (fixed == 0) fixed = n;  // the first row sets the count
      if (n != fixed) {
        TextTableOptions shown = options;
        shown.columns = fixed;
        throw InputError(path, line_no,
                         "expected " + ExpectedColumns(shown) + ", found " + std::to_string(n));
      }
    }
    TextRow row;
    row.line = line_no;
    row.values.reserve(fields.size());
    for (size_t c = 0; c < fields.size(); ++c) {
      row.values.push_back(
          ParseFiniteDouble(fields[c], path, line_no, "column " + std::to_string(c + 1)));
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace rsslam
