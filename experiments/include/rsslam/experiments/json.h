// A small JSON value with a writer and a reader, enough for manifest.json,
// metrics.json and `bench --json` (no dependency). Objects keep insertion
// order so files are stable byte for byte. Numbers print with round-trip
// precision (the shortest of %.15g..%.17g that reads back equal); NaN and
// infinities print as null, since JSON has no spelling for them.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace rsslam {

class Json {
 public:
  enum class Type { kNull, kBool, kInteger, kNumber, kString, kArray, kObject };

  Json() = default;  // null
  Json(std::nullptr_t) {}
  Json(bool value) : type_(Type::kBool), bool_(value) {}
  Json(int value) : type_(Type::kInteger), integer_(value) {}
  Json(long value) : type_(Type::kInteger), integer_(value) {}
  Json(long long value) : type_(Type::kInteger), integer_(value) {}
  Json(unsigned value) : type_(Type::kInteger), integer_(value) {}
  // Values above INT64_MAX are stored as numbers (doubles).
  Json(unsigned long value);
  Json(unsigned long long value);
  Json(double value) : type_(Type::kNumber), number_(value) {}
  Json(const char* value) : type_(Type::kString), string_(value) {}
  Json(std::string value) : type_(Type::kString), string_(std::move(value)) {}

  static Json Array() { return Json(Type::kArray); }
  static Json Object() { return Json(Type::kObject); }

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_number() const { return type_ == Type::kNumber || type_ == Type::kInteger; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_object() const { return type_ == Type::kObject; }
  bool is_array() const { return type_ == Type::kArray; }

  // Accessors throw std::logic_error on a type mismatch.
  bool AsBool() const;
  double AsNumber() const;  // integers converted
  int64_t AsInteger() const;
  const std::string& AsString() const;

  // Arrays. Append returns the array, for chaining.
  Json& Append(Json value);
  const std::vector<Json>& items() const;
  // Objects: Set replaces an existing key in place (keeps its position) and
  // returns the member's value.
  Json& Set(const std::string& key, Json value);
  // nullptr when absent or when this is not an object.
  const Json* Find(const std::string& key) const;
  // Follows "a.b.c" through nested objects; nullptr when any step is absent.
  const Json* FindPath(const std::string& dotted_path) const;
  const std::vector<std::pair<std::string, Json>>& members() const;

  // indent < 0: one line; otherwise pretty-printed with `indent` spaces.
  std::string Dump(int indent = 2) const;

  bool operator==(const Json& other) const;
  bool operator!=(const Json& other) const { return !(*this == other); }

 private:
  explicit Json(Type type) : type_(type) {}
  void DumpTo(std::string* out, int indent, int depth) const;

  Type type_ = Type::kNull;
  bool bool_ = false;
  int64_t integer_ = 0;
  double number_ = 0;
  std::string string_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> members_;
};

// Shortest decimal text of `value` that strtod reads back to the same
// double ("nan", "inf", "-inf" for the non-finite values).
std::string FormatDouble(double value);
// `text` as a JSON string literal, quotes included (control characters
// escaped as \uXXXX; UTF-8 passed through).
std::string JsonQuote(const std::string& text);

// Parses JSON text (RFC 8259; \u escapes decoded to UTF-8). Throws
// InputError(file, line, what) on malformed input.
Json ParseJson(const std::string& text, const std::string& file = "<json>");
// Reads and parses a file; InputError when it cannot be read or parsed.
Json ReadJsonFile(const std::string& path);

}  // namespace rsslam
