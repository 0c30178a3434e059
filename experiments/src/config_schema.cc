#include "rsslam/experiments/config_schema.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <set>
#include <stdexcept>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/json.h"

namespace rsslam {

namespace fs = std::filesystem;

namespace {

int LineOf(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return mark.line >= 0 ? mark.line + 1 : 0;
}

// Plain (unquoted) scalars only: `n: "3"` is a string in YAML, not a number.
bool PlainScalar(const YAML::Node& node, std::string* text) {
  if (!node.IsScalar() || node.Tag() == "!") return false;
  *text = node.Scalar();
  return true;
}

bool ParseSigned(const YAML::Node& node, long long lo, long long hi, long long* value) {
  std::string text;
  if (!PlainScalar(node, &text) || text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (errno != 0 || *end != '\0' || v < lo || v > hi) return false;
  *value = v;
  return true;
}

bool ParseUnsigned(const YAML::Node& node, unsigned long long hi, unsigned long long* value) {
  std::string text;
  if (!PlainScalar(node, &text) || text.empty() || text[0] == '-') return false;
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
  if (errno != 0 || *end != '\0' || v > hi) return false;
  *value = v;
  return true;
}

bool ParseReal(const YAML::Node& node, double* value) {
  std::string text;
  if (!PlainScalar(node, &text) || text.empty()) return false;
  std::string lower = text;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  // YAML 1.2 spellings of the non-finite values.
  if (lower == ".nan") {
    *value = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (lower == ".inf" || lower == "+.inf") {
    *value = std::numeric_limits<double>::infinity();
    return true;
  }
  if (lower == "-.inf") {
    *value = -std::numeric_limits<double>::infinity();
    return true;
  }
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (*end != '\0') return false;
  *value = v;
  return true;
}

std::string YamlDouble(double value) {
  if (std::isnan(value)) return ".nan";
  if (std::isinf(value)) return value > 0 ? ".inf" : "-.inf";
  return FormatDouble(value);
}

template <typename T>
bool ParseSignedAs(const YAML::Node& node, T* value) {
  long long v = 0;
  if (!ParseSigned(node, std::numeric_limits<T>::min(), std::numeric_limits<T>::max(), &v))
    return false;
  *value = static_cast<T>(v);
  return true;
}

template <typename T>
bool ParseUnsignedAs(const YAML::Node& node, T* value) {
  unsigned long long v = 0;
  if (!ParseUnsigned(node, std::numeric_limits<T>::max(), &v)) return false;
  *value = static_cast<T>(v);
  return true;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) out += (i ? ", " : "") + names[i];
  return out;
}

std::string DescribeNode(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing (null)";
  if (node.IsMap()) return "a mapping";
  if (node.IsSequence()) return "a list";
  return (node.Tag() == "!" ? "the quoted string '" : "'") + node.Scalar() + "'";
}

std::string Where(const std::string& prefix) {
  return prefix.empty() ? "the top level" : "'" + prefix + "'";
}

std::string Join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

std::vector<std::string> SplitPath(const std::string& dotted) {
  std::vector<std::string> parts;
  size_t begin = 0;
  while (true) {
    const size_t dot = dotted.find('.', begin);
    parts.push_back(dotted.substr(begin, dot == std::string::npos ? dot : dot - begin));
    if (dot == std::string::npos) break;
    begin = dot + 1;
  }
  return parts;
}

// Whether `word` occurs in `text` not as part of a longer identifier.
bool MentionsKey(const std::string& text, const std::string& word) {
  const auto ident = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.';
  };
  for (size_t at = text.find(word); at != std::string::npos; at = text.find(word, at + 1)) {
    const bool left = at == 0 || !ident(text[at - 1]);
    const size_t after = at + word.size();
    const bool right = after >= text.size() || !ident(text[after]) ||
                       (text[after] == '.' && (after + 1 >= text.size() || !ident(text[after + 1])));
    if (left && right) return true;
  }
  return false;
}

}  // namespace

// --- ConfigValue -------------------------------------------------------------

std::string ConfigValue<bool>::Expected() { return "a boolean (true or false)"; }
bool ConfigValue<bool>::Parse(const YAML::Node& node, bool* value) {
  std::string text;
  if (!PlainScalar(node, &text)) return false;
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (text == "true" || text == "yes" || text == "on") {
    *value = true;
    return true;
  }
  if (text == "false" || text == "no" || text == "off") {
    *value = false;
    return true;
  }
  return false;
}
void ConfigValue<bool>::Emit(YAML::Emitter& out, const bool& value) {
  out << std::string(value ? "true" : "false");
}

#define RSSLAM_INTEGER_CONFIG_VALUE(T, PARSE, WHAT)                                      \
  std::string ConfigValue<T>::Expected() { return WHAT; }                                \
  bool ConfigValue<T>::Parse(const YAML::Node& node, T* value) { return PARSE(node, value); } \
  void ConfigValue<T>::Emit(YAML::Emitter& out, const T& value) { out << std::to_string(value); }
RSSLAM_INTEGER_CONFIG_VALUE(int, ParseSignedAs<int>, "an integer")
RSSLAM_INTEGER_CONFIG_VALUE(long, ParseSignedAs<long>, "an integer")
RSSLAM_INTEGER_CONFIG_VALUE(long long, ParseSignedAs<long long>, "an integer")
RSSLAM_INTEGER_CONFIG_VALUE(unsigned, ParseUnsignedAs<unsigned>, "a non-negative integer")
RSSLAM_INTEGER_CONFIG_VALUE(unsigned long, ParseUnsignedAs<unsigned long>,
                            "a non-negative integer")
RSSLAM_INTEGER_CONFIG_VALUE(unsigned long long, ParseUnsignedAs<unsigned long long>,
                            "a non-negative integer")
#undef RSSLAM_INTEGER_CONFIG_VALUE

std::string ConfigValue<double>::Expected() { return "a number"; }
bool ConfigValue<double>::Parse(const YAML::Node& node, double* value) {
  return ParseReal(node, value);
}
void ConfigValue<double>::Emit(YAML::Emitter& out, const double& value) {
  out << YamlDouble(value);
}

std::string ConfigValue<float>::Expected() { return "a number"; }
bool ConfigValue<float>::Parse(const YAML::Node& node, float* value) {
  double v = 0;
  if (!ParseReal(node, &v)) return false;
  *value = static_cast<float>(v);
  return true;
}
void ConfigValue<float>::Emit(YAML::Emitter& out, const float& value) {
  // The shortest double text of a float reads back to the same float.
  out << YamlDouble(static_cast<double>(value));
}

std::string ConfigValue<std::string>::Expected() { return "a string"; }
bool ConfigValue<std::string>::Parse(const YAML::Node& node, std::string* value) {
  if (!node.IsScalar()) return false;
  *value = node.Scalar();
  return true;
}
void ConfigValue<std::string>::Emit(YAML::Emitter& out, const std::string& value) {
  // Quoted, so "06" stays a string for every YAML reader.
  out << YAML::DoubleQuoted << value;
}

// --- SectionSpec, Binder -----------------------------------------------------

namespace config_internal {

const FieldSpec* SectionSpec::Find(const std::string& key) const {
  for (const FieldSpec& field : fields)
    if (field.key == key) return &field;
  return nullptr;
}

std::vector<std::string> SectionSpec::Keys() const {
  std::vector<std::string> keys;
  for (const FieldSpec& field : fields) keys.push_back(field.key);
  return keys;
}

}  // namespace config_internal

std::string Binder::Join(const std::vector<std::string>& names) { return JoinNames(names); }

Binder& Binder::Add(config_internal::FieldSpec field) {
  // Binding the same key twice is a bug in the binding function.
  if (spec_->Find(field.key) != nullptr)
    throw std::logic_error("config schema: key '" + field.key + "' bound twice");
  spec_->fields.push_back(std::move(field));
  return *this;
}

Binder& Binder::Check(std::function<bool(std::string*)> check) {
  spec_->checks.push_back(std::move(check));
  return *this;
}

// --- ConfigSchema: loading ---------------------------------------------------

void ConfigSchema::ApplySection(const config_internal::SectionSpec& spec, const YAML::Node& node,
                                const std::string& prefix, const std::string& file) {
  if (!node.IsMap()) {
    throw InputError(file, LineOf(node),
                     Where(prefix) + " expects a mapping with keys " + JoinNames(spec.Keys()) +
                         "; got " + DescribeNode(node));
  }
  std::set<std::string> seen;
  for (const auto& entry : node) {
    const std::string key = entry.first.IsScalar() ? entry.first.Scalar() : "";
    if (prefix.empty() && key == "include" && spec.Find("include") == nullptr) continue;
    const config_internal::FieldSpec* field = spec.Find(key);
    if (field == nullptr) {
      throw InputError(file, LineOf(entry.first),
                       "unknown key '" + key + "' in " + Where(prefix) +
                           "; valid keys: " + JoinNames(spec.Keys()));
    }
    if (!seen.insert(key).second) {
      throw InputError(file, LineOf(entry.first),
                       "key '" + Join(prefix, key) + "' given twice in the same mapping");
    }
    ApplyValue(*field, entry.second, Join(prefix, key), file, LineOf(entry.first));
  }
}

void ConfigSchema::ApplyValue(const config_internal::FieldSpec& field, const YAML::Node& node,
                              const std::string& path, const std::string& file, int key_line) {
  // yaml-cpp marks an empty value (`key:`) at the next token: use the key's line.
  const int line = (node.IsNull() && key_line > 0) || LineOf(node) == 0 ? key_line : LineOf(node);
  if (field.is_section()) {
    if (field.optional) {
      if (node.IsNull()) {
        field.reset();
        origins_[path] = ConfigLocation{file, line};
        return;
      }
      field.engage();
    }
    config_internal::SectionSpec sub;
    field.build(&sub);
    origins_[path] = ConfigLocation{file, line};
    ApplySection(sub, node, path, file);
    return;
  }
  bool ok = false;
  try {
    ok = field.parse(node);
  } catch (const std::invalid_argument&) {
    ok = false;  // an enum name FromString does not know
  }
  if (!ok) {
    throw InputError(file, line,
                     "'" + path + "' expects " + field.expected + "; got " + DescribeNode(node));
  }
  origins_[path] = ConfigLocation{file, line};
}

void ConfigSchema::Apply(const YAML::Node& mapping, const std::string& file) {
  config_internal::SectionSpec root;
  build_(&root);
  ApplySection(root, mapping, "", file);
}

void ConfigSchema::ApplyDocument(const YAML::Node& root, const std::string& file,
                                 const std::string& base_dir, std::vector<std::string>* stack) {
  if (!root.IsDefined() || root.IsNull()) return;  // an empty file changes nothing
  config_internal::SectionSpec spec;
  build_(&spec);
  if (root.IsMap() && spec.Find("include") == nullptr && root["include"]) {
    const YAML::Node include = root["include"];
    std::vector<YAML::Node> items;
    if (include.IsSequence()) {
      for (const auto& item : include) items.push_back(item);
    } else {
      items.push_back(include);
    }
    for (const YAML::Node& item : items) {
      if (!item.IsScalar() || item.Scalar().empty()) {
        throw InputError(file, LineOf(item),
                         "'include' expects a file name or a list of file names; got " +
                             DescribeNode(item));
      }
      fs::path target = item.Scalar();
      if (target.is_relative()) target = fs::path(base_dir) / target;
      std::error_code ec;
      if (!fs::is_regular_file(target, ec)) {
        throw InputError(file, LineOf(item),
                         "cannot read included file '" + item.Scalar() + "' (looked for " +
                             target.string() + ")");
      }
      const std::string canonical = fs::weakly_canonical(target, ec).string();
      if (std::find(stack->begin(), stack->end(), canonical) != stack->end()) {
        std::string chain;
        for (const auto& f : *stack) chain += f + " -> ";
        throw InputError(file, LineOf(item), "include cycle: " + chain + canonical);
      }
      ApplyFileImpl(target.string(), stack);
    }
  }
  ApplySection(spec, root, "", file);
}

void ConfigSchema::ApplyFileImpl(const std::string& path, std::vector<std::string>* stack) {
  std::error_code ec;
  stack->push_back(fs::weakly_canonical(path, ec).string());
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw InputError(path, 0, "cannot open the config file");
  } catch (const YAML::ParserException& e) {
    throw InputError(path, e.mark.line >= 0 ? e.mark.line + 1 : 0, "YAML syntax: " + e.msg);
  }
  ApplyDocument(root, path, fs::path(path).parent_path().string().empty()
                                ? std::string(".")
                                : fs::path(path).parent_path().string(),
                stack);
  stack->pop_back();
}

void ConfigSchema::ApplyFile(const std::string& path) {
  main_file_ = path;
  std::vector<std::string> stack;
  ApplyFileImpl(path, &stack);
}

void ConfigSchema::ApplyString(const std::string& text, const std::string& name,
                               const std::string& base_dir) {
  main_file_ = name;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw InputError(name, e.mark.line >= 0 ? e.mark.line + 1 : 0, "YAML syntax: " + e.msg);
  }
  std::vector<std::string> stack;
  ApplyDocument(root, name, base_dir, &stack);
}

void ConfigSchema::Set(const std::string& dotted_path, const YAML::Node& value,
                       const ConfigLocation& where) {
  const std::vector<std::string> parts = SplitPath(dotted_path);
  config_internal::SectionSpec spec;
  build_(&spec);
  std::string prefix;
  for (size_t i = 0; i < parts.size(); ++i) {
    const config_internal::FieldSpec* field = spec.Find(parts[i]);
    if (field == nullptr) {
      throw InputError(where.file, where.line,
                       "unknown option path '" + dotted_path + "': no key '" + parts[i] +
                           "' in " + Where(prefix) + "; valid keys: " + JoinNames(spec.Keys()));
    }
    const std::string path = Join(prefix, parts[i]);
    if (i + 1 == parts.size()) {
      // A value built in code has no mark: the caller's line stands for it.
      ApplyValue(*field, value, path, where.file, where.line);
      return;
    }
    if (!field->is_section()) {
      throw InputError(where.file, where.line,
                       "unknown option path '" + dotted_path + "': '" + path +
                           "' is a value, not a section");
    }
    if (field->optional) field->engage();
    config_internal::SectionSpec sub;
    field->build(&sub);
    spec = std::move(sub);
    prefix = path;
  }
}

bool ConfigSchema::HasPath(const std::string& dotted_path) const {
  const std::vector<std::string> parts = SplitPath(dotted_path);
  config_internal::SectionSpec spec;
  build_(&spec);
  for (size_t i = 0; i < parts.size(); ++i) {
    const config_internal::FieldSpec* field = spec.Find(parts[i]);
    if (field == nullptr) return false;
    if (i + 1 == parts.size()) return true;
    if (!field->is_section()) return false;
    config_internal::SectionSpec sub;
    field->build(&sub);
    spec = std::move(sub);
  }
  return false;
}

std::vector<std::string> ConfigSchema::Keys(const std::string& dotted_path) const {
  config_internal::SectionSpec spec;
  build_(&spec);
  if (dotted_path.empty()) return spec.Keys();
  for (const std::string& part : SplitPath(dotted_path)) {
    const config_internal::FieldSpec* field = spec.Find(part);
    if (field == nullptr || !field->is_section()) return {};
    config_internal::SectionSpec sub;
    field->build(&sub);
    spec = std::move(sub);
  }
  return spec.Keys();
}

// --- ConfigSchema: validation and writing -----------------------------------

void ConfigSchema::ValidateSection(const config_internal::SectionSpec& spec,
                                   const std::string& prefix) const {
  // Nested sections first: their messages are the more specific ones.
  for (const config_internal::FieldSpec& field : spec.fields) {
    if (!field.is_section() || (field.optional && !field.present())) continue;
    config_internal::SectionSpec sub;
    field.build(&sub);
    ValidateSection(sub, Join(prefix, field.key));
  }
  for (const auto& check : spec.checks) {
    std::string error;
    if (check(&error)) continue;
    if (error.empty()) error = "failed its validity check";
    // Point at the key the message names (the longest such path), else at
    // the section, else at the file.
    ConfigLocation where{main_file_, 0};
    size_t best = 0;
    const std::string head = prefix.empty() ? "" : prefix + ".";
    for (const auto& [path, location] : origins_) {
      if (path.compare(0, head.size(), head) != 0 || path.size() == head.size()) continue;
      const std::string relative = path.substr(head.size());
      if (relative.size() > best && MentionsKey(error, relative)) {
        best = relative.size();
        where = location;
      }
    }
    if (best == 0) {
      const auto it = origins_.find(prefix);
      if (it != origins_.end()) where = it->second;
    }
    throw InputError(where.file, where.line,
                     "invalid " + (prefix.empty() ? std::string("config") : "'" + prefix + "'") +
                         ": " + error);
  }
}

void ConfigSchema::Validate() const {
  config_internal::SectionSpec root;
  build_(&root);
  ValidateSection(root, "");
}

namespace {

void EmitSection(YAML::Emitter& out, const config_internal::SectionSpec& spec) {
  out << YAML::BeginMap;
  for (const config_internal::FieldSpec& field : spec.fields) {
    std::string comment = field.help;
    if (!field.choices.empty())
      comment += (comment.empty() ? "" : "; ") + std::string("one of: ") + JoinNames(field.choices);
    out << YAML::Key << field.key;
    if (field.is_section()) {
      if (!comment.empty()) out << YAML::Comment(comment);
      out << YAML::Value;
      if (field.optional && !field.present()) {
        out << YAML::Null;
        continue;
      }
      config_internal::SectionSpec sub;
      field.build(&sub);
      EmitSection(out, sub);
    } else {
      out << YAML::Value;
      field.emit(out);
      if (!comment.empty()) out << YAML::Comment(comment);
    }
  }
  out << YAML::EndMap;
}

}  // namespace

std::string ConfigSchema::ToYaml() const {
  config_internal::SectionSpec root;
  build_(&root);
  YAML::Emitter out;
  EmitSection(out, root);
  std::string text = out.c_str();
  if (text.empty() || text.back() != '\n') text += '\n';
  return text;
}

}  // namespace rsslam
