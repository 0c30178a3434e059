#include "rsslam/experiments/json.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "rsslam/core/errors.h"

namespace rsslam {

Json::Json(unsigned long value) {
  if (value <= static_cast<unsigned long>(std::numeric_limits<int64_t>::max())) {
    type_ = Type::kInteger;
    integer_ = static_cast<int64_t>(value);
  } else {
    type_ = Type::kNumber;
    number_ = static_cast<double>(value);
  }
}

Json::Json(unsigned long long value) : Json(static_cast<unsigned long>(value)) {}

bool Json::AsBool() const {
  if (type_ != Type::kBool) throw std::logic_error("Json: not a bool");
  return bool_;
}

double Json::AsNumber() const {
  if (type_ == Type::kInteger) return static_cast<double>(integer_);
  if (type_ != Type::kNumber) throw std::logic_error("Json: not a number");
  return number_;
}

int64_t Json::AsInteger() const {
  if (type_ == Type::kInteger) return integer_;
  if (type_ == Type::kNumber && std::floor(number_) == number_ &&
      std::fabs(number_) < 9.2e18)
    return static_cast<int64_t>(number_);
  throw std::logic_error("Json: not an integer");
}

const std::string& Json::AsString() const {
  if (type_ != Type::kString) throw std::logic_error("Json: not a string");
  return string_;
}

Json& Json::Append(Json value) {
  if (type_ != Type::kArray) throw std::logic_error("Json: Append on a non-array");
  items_.push_back(std::move(value));
  return *this;
}

const std::vector<Json>& Json::items() const {
  if (type_ != Type::kArray) throw std::logic_error("Json: not an array");
  return items_;
}

Json& Json::Set(const std::string& key, Json value) {
  if (type_ != Type::kObject) throw std::logic_error("Json: Set on a non-object");
  for (auto& member : members_) {
    if (member.first == key) {
      member.second = std::move(value);
      return member.second;
    }
  }
  members_.emplace_back(key, std::move(value));
  return members_.back().second;
}

const Json* Json::Find(const std::string& key) const {
  if (type_ != Type::kObject) return nullptr;
  for (const auto& member : members_)
    if (member.first == key) return &member.second;
  return nullptr;
}

const Json* Json::FindPath(const std::string& dotted_path) const {
  const Json* node = this;
  size_t begin = 0;
  while (node != nullptr) {
    const size_t dot = dotted_path.find('.', begin);
    node = node->Find(dotted_path.substr(begin, dot == std::string::npos ? dot : dot - begin));
    if (dot == std::string::npos) return node;
    begin = dot + 1;
  }
  return nullptr;
}

const std::vector<std::pair<std::string, Json>>& Json::members() const {
  if (type_ != Type::kObject) throw std::logic_error("Json: not an object");
  return members_;
}

bool Json::operator==(const Json& other) const {
  if (is_number() && other.is_number()) {
    if (type_ == Type::kInteger && other.type_ == Type::kInteger)
      return integer_ == other.integer_;
    return AsNumber() == other.AsNumber();
  }
  if (type_ != other.type_) return false;
  switch (type_) {
    case Type::kNull: return true;
    case Type::kBool: return bool_ == other.bool_;
    case Type::kString: return string_ == other.string_;
    case Type::kArray: return items_ == other.items_;
    case Type::kObject: return members_ == other.members_;
    default: return false;
  }
}

std::string FormatDouble(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buffer[40];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof(buffer), "%.*g", precision, value);
    if (std::strtod(buffer, nullptr) == value) break;
  }
  return buffer;
}

std::string JsonQuote(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buffer[8];
          std::snprintf(buffer, sizeof(buffer), "\\u%04x", static_cast<unsigned char>(c));
          out += buffer;
        } else {
          out += c;
        }
    }
  }
  out += '"';
  return out;
}

void Json::DumpTo(std::string* out, int indent, int depth) const {
  const auto newline = [&](int level) {
    if (indent < 0) return;
    *out += '\n';
    out->append(static_cast<size_t>(indent * level), ' ');
  };
  switch (type_) {
    case Type::kNull: *out += "null"; break;
    case Type::kBool: *out += bool_ ? "true" : "false"; break;
    case Type::kInteger: *out += std::to_string(integer_); break;
    case Type::kNumber: *out += std::isfinite(number_) ? FormatDouble(number_) : "null"; break;
    case Type::kString: *out += JsonQuote(string_); break;
    case Type::kArray:
      if (items_.empty()) {
        *out += "[]";
        break;
      }
      *out += '[';
      for (size_t i = 0; i < items_.size(); ++i) {
        if (i > 0) *out += indent < 0 ? ", " : ",";
        newline(depth + 1);
        items_[i].DumpTo(out, indent, depth + 1);
      }
      newline(depth);
      *out += ']';
      break;
    case Type::kObject:
      if (members_.empty()) {
        *out += "{}";
        break;
      }
      *out += '{';
      for (size_t i = 0; i < members_.size(); ++i) {
        if (i > 0) *out += indent < 0 ? ", " : ",";
        newline(depth + 1);
        *out += JsonQuote(members_[i].first);
        *out += ": ";
        members_[i].second.DumpTo(out, indent, depth + 1);
      }
      newline(depth);
      *out += '}';
      break;
  }
}

std::string Json::Dump(int indent) const {
  std::string out;
  DumpTo(&out, indent, 0);
  return out;
}

namespace {

class Parser {
 public:
  Parser(const std::string& text, const std::string& file) : text_(text), file_(file) {}

  Json ParseDocument() {
    SkipSpace();
    Json value = ParseValue(0);
    SkipSpace();
    if (pos_ != text_.size()) Fail("unexpected text after the JSON value");
    return value;
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    int line = 1;
    for (size_t i = 0; i < pos_ && i < text_.size(); ++i)
      if (text_[i] == '\n') ++line;
    throw InputError(file_, line, what);
  }

  void SkipSpace() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' ||
                                   text_[pos_] == '\n' || text_[pos_] == '\r'))
      ++pos_;
  }

  bool Consume(const char* literal) {
    const size_t n = std::char_traits<char>::length(literal);
    if (text_.compare(pos_, n, literal) != 0) return false;
    pos_ += n;
    return true;
  }

  void Expect(char c) {
    SkipSpace();
    if (pos_ >= text_.size() || text_[pos_] != c)
      Fail(std::string("expected '") + c + "'");
    ++pos_;
  }

  Json ParseValue(int depth) {
    if (depth > 200) Fail("nesting deeper than 200 levels");
    SkipSpace();
    if (pos_ >= text_.size()) Fail("unexpected end of input, expected a value");
    const char c = text_[pos_];
    if (c == '{') return ParseObject(depth);
    if (c == '[') return ParseArray(depth);
    if (c == '"') return Json(ParseString());
    if (Consume("null")) return Json();
    if (Consume("true")) return Json(true);
    if (Consume("false")) return Json(false);
    if (c == '-' || (c >= '0' && c <= '9')) return ParseNumber();
    Fail(std::string("unexpected character '") + c + "', expected a value");
  }

  Json ParseObject(int depth) {
    ++pos_;
    Json object = Json::Object();
    SkipSpace();
    if (pos_ < text_.size() && text_[pos_] == '}') {
      ++pos_;
      return object;
    }
    while (true) {
      SkipSpace();
      if (pos_ >= text_.size() || text_[pos_] != '"') Fail("expected a string key");
      std::string key = ParseString();
      Expect(':');
      object.Set(key, ParseValue(depth + 1));
      SkipSpace();
      if (pos_ < text_.size() && text_[pos_] == ',') {
        ++pos_;
        continue;
      }
      Expect('}');
      return object;
    }
  }

  Json ParseArray(int depth) {
    ++pos_;
    Json array = Json::Array();
    SkipSpace();
    if (pos_ < text_.size() && text_[pos_] == ']') {
      ++pos_;
      return array;
    }
    while (true) {
      array.Append(ParseValue(depth + 1));
      SkipSpace();
      if (pos_ < text_.size() && text_[pos_] == ',') {
        ++pos_;
        continue;
      }
      Expect(']');
      return array;
    }
  }

  static void AppendUtf8(uint32_t code, std::string* out) {
    if (code < 0x80) {
      *out += static_cast<char>(code);
    } else if (code < 0x800) {
      *out += static_cast<char>(0xC0 | (code >> 6));
      *out += static_cast<char>(0x80 | (code & 0x3F));
    } else if (code < 0x10000) {
      *out += static_cast<char>(0xE0 | (code >> 12));
      *out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      *out += static_cast<char>(0x80 | (code & 0x3F));
    } else {
      *out += static_cast<char>(0xF0 | (code >> 18));
      *out += static_cast<char>(0x80 | ((code >> 12) & 0x3F));
      *out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      *out += static_cast<char>(0x80 | (code & 0x3F));
    }
  }

  uint32_t ParseHex4() {
    if (pos_ + 4 > text_.size()) Fail("truncated \\u escape");
    uint32_t code = 0;
    for (int i = 0; i < 4; ++i) {
      const char h = text_[pos_++];
      code <<= 4;
      if (h >= '0' && h <= '9') code |= static_cast<uint32_t>(h - '0');
      else if (h >= 'a' && h <= 'f') code |= static_cast<uint32_t>(h - 'a' + 10);
      else if (h >= 'A' && h <= 'F') code |= static_cast<uint32_t>(h - 'A' + 10);
      else Fail("bad hex digit in \\u escape");
    }
    return code;
  }

  std::string ParseString() {
    ++pos_;  // opening quote
    std::string out;
    while (true) {
      if (pos_ >= text_.size()) Fail("unterminated string");
      const char c = text_[pos_++];
      if (c == '"') return out;
      if (static_cast<unsigned char>(c) < 0x20) Fail("control character in a string");
      if (c != '\\') {
        out += c;
        continue;
      }
      if (pos_ >= text_.size()) Fail("unterminated escape");
      const char e = text_[pos_++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          uint32_t code = ParseHex4();
          if (code >= 0xD800 && code < 0xDC00 && Consume("\\u")) {
            const uint32_t low = ParseHex4();
            if (low < 0xDC00 || low >= 0xE000) Fail("bad surrogate pair");
            code = 0x10000 + ((code - 0xD800) << 10) + (low - 0xDC00);
          }
          AppendUtf8(code, &out);
          break;
        }
        default: Fail(std::string("bad escape '\\") + e + "'");
      }
    }
  }

  Json ParseNumber() {
    const size_t begin = pos_;
    bool integral = true;
    if (text_[pos_] == '-') ++pos_;
    const auto digits = [&] {
      const size_t start = pos_;
      while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') ++pos_;
      if (pos_ == start) Fail("expected a digit");
    };
    digits();
    if (pos_ < text_.size() && text_[pos_] == '.') {
      integral = false;
      ++pos_;
      digits();
    }
    if (pos_ < text_.size() && (text_[pos_] == 'e' || text_[pos_] == 'E')) {
      integral = false;
      ++pos_;
      if (pos_ < text_.size() && (text_[pos_] == '+' || text_[pos_] == '-')) ++pos_;
      digits();
    }
    const std::string token = text_.substr(begin, pos_ - begin);
    if (integral) {
      errno = 0;
      char* end = nullptr;
      const long long value = std::strtoll(token.c_str(), &end, 10);
      if (errno == 0) return Json(value);
    }
    return Json(std::strtod(token.c_str(), nullptr));
  }

  const std::string& text_;
  const std::string& file_;
  size_t pos_ = 0;
};

}  // namespace

Json ParseJson(const std::string& text, const std::string& file) {
  return Parser(text, file).ParseDocument();
}

Json ReadJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "cannot open the file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return ParseJson(text.str(), path);
}

}  // namespace rsslam
