// Reading numeric text tables (trajectories, calibration, timestamps, IMU
// csv) with the checks of the README's "Bad input" rules: every row must
// have the expected number of columns and every value must be a finite
// number; a failure is an InputError naming the file, the line and what was
// expected.
#pragma once

#include <string>
#include <vector>

namespace rsslam {

struct TextTableOptions {
  // Characters that separate values; runs of separators count as one.
  std::string separators = " \t";
  // Lines starting with this prefix (after leading blanks) are skipped; empty
  // disables comments.
  std::string comment_prefix = "#";
  // Number of columns every data row must have; 0 accepts any count but
  // requires all rows to have the same one.
  int columns = 0;
  // Alternatively the smallest and largest accepted column counts (both > 0
  // override `columns`).
  int min_columns = 0;
  int max_columns = 0;
  // What the columns are, for error messages ("timestamp tx ty tz qx qy qz qw").
  std::string column_names;
};

struct TextRow {
  int line = 0;  // 1-based line number in the file
  std::vector<double> values;
};

// Reads every non-empty, non-comment line. Throws InputError when the file
// cannot be opened, a row has the wrong number of columns, or a value is not
// a finite number.
std::vector<TextRow> ReadTextTable(const std::string& path, const TextTableOptions& options);

// Parses one finite double from text, throwing InputError(file, line, ...)
// naming `what` otherwise.
double ParseFiniteDouble(const std::string& text, const std::string& file, int line,
                         const std::string& what);

}  // namespace rsslam
