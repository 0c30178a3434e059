// Binding plain Options structs to YAML by name, once (STYLE.md rule 6: the
// library takes plain structs, parsing lives in experiments/). A section is
// one function that names its fields:
//
//   void BindResampling(Binder& b, ResamplingOptions* o) {
//     b.Enum("scheme", &o->scheme, ToString, ResamplingSchemeFromString,
//            {ResamplingScheme::kSystematic, ResamplingScheme::kMultinomial},
//            "resampling scheme");
//     b.Field("ess_threshold", &o->ess_threshold, "resample when ESS / N falls below this");
//     b.CheckValid(o);
//   }
//   ... b.Section("resampling", &options->resampling, BindResampling);
//
// The same binding loads a YAML mapping on top of the current values
// (unknown keys, wrong types and bad enum names are InputErrors naming the
// file, the line, the key and the valid keys or choices), sets one option by
// dotted path (sweeps), validates every section (IsValid) and writes the
// effective config back as YAML, so Load(Write(x)) == x.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace rsslam {

// Where a value was set: file and 1-based line (0 when not known).
struct ConfigLocation {
  std::string file;
  int line = 0;
};

// How a leaf type reads from and writes to a YAML scalar (or a flow list).
// Specialised for bool, int, unsigned, long, unsigned long, long long,
// unsigned long long, double, float, std::string and std::vector of those.
template <typename T, typename Enable = void>
struct ConfigValue;

#define RSSLAM_DECLARE_CONFIG_VALUE(T)                            \
  template <>                                                     \
  struct ConfigValue<T> {                                         \
    static std::string Expected();                                \
    static bool Parse(const YAML::Node& node, T* value);          \
    static void Emit(YAML::Emitter& out, const T& value);         \
  }
RSSLAM_DECLARE_CONFIG_VALUE(bool);
RSSLAM_DECLARE_CONFIG_VALUE(int);
RSSLAM_DECLARE_CONFIG_VALUE(unsigned);
RSSLAM_DECLARE_CONFIG_VALUE(long);
RSSLAM_DECLARE_CONFIG_VALUE(unsigned long);
RSSLAM_DECLARE_CONFIG_VALUE(long long);
RSSLAM_DECLARE_CONFIG_VALUE(unsigned long long);
RSSLAM_DECLARE_CONFIG_VALUE(float);
RSSLAM_DECLARE_CONFIG_VALUE(double);
RSSLAM_DECLARE_CONFIG_VALUE(std::string);
#undef RSSLAM_DECLARE_CONFIG_VALUE

template <typename T>
struct ConfigValue<std::vector<T>> {
  static std::string Expected() { return "a list, each " + ConfigValue<T>::Expected(); }
  static bool Parse(const YAML::Node& node, std::vector<T>* value) {
    if (!node.IsSequence()) return false;
    std::vector<T> parsed(node.size());
    for (size_t i = 0; i < node.size(); ++i)
      if (!ConfigValue<T>::Parse(node[i], &parsed[i])) return false;
    *value = std::move(parsed);
    return true;
  }
  static void Emit(YAML::Emitter& out, const std::vector<T>& value) {
    out << YAML::Flow << YAML::BeginSeq;
    for (const T& item : value) ConfigValue<T>::Emit(out, item);
    out << YAML::EndSeq;
  }
};

namespace config_internal {

struct SectionSpec;

// One key of a section: a leaf (parse + emit) or a nested section (build).
struct FieldSpec {
  std::string key;
  std::string help;
  std::string expected;              // leaf: "an integer", "one of: a, b"
  std::vector<std::string> choices;  // enums
  // Leaf. `parse` returns false when the node does not hold the type; it may
  // throw std::invalid_argument with a reason (an enum name not known).
  std::function<bool(const YAML::Node&)> parse;
  std::function<void(YAML::Emitter&)> emit;
  // Section: fills `spec` with the nested object's fields. For an optional
  // section, `present` says whether it holds a value, `engage` creates one
  // (default-constructed) and `reset` clears it.
  std::function<void(SectionSpec* spec)> build;
  bool optional = false;
  std::function<bool()> present;
  std::function<void()> engage;
  std::function<void()> reset;

  bool is_section() const { return static_cast<bool>(build); }
};

struct SectionSpec {
  std::vector<FieldSpec> fields;
  std::vector<std::function<bool(std::string*)>> checks;

  const FieldSpec* Find(const std::string& key) const;
  std::vector<std::string> Keys() const;
};

}  // namespace config_internal

class Binder {
 public:
  explicit Binder(config_internal::SectionSpec* spec) : spec_(spec) {}

  // A leaf field of a type ConfigValue knows.
  template <typename T>
  Binder& Field(const std::string& key, T* value, const std::string& help = "") {
    config_internal::FieldSpec field = Leaf(key, help);
    field.expected = ConfigValue<T>::Expected();
    field.parse = [value](const YAML::Node& node) { return ConfigValue<T>::Parse(node, value); };
    field.emit = [value](YAML::Emitter& out) { ConfigValue<T>::Emit(out, *value); };
    return Add(std::move(field));
  }

  // An enum class by name (STYLE.md rule 2). `values` lists every value, for
  // the error message and the effective config's comment; `from_string`
  // parses (it may accept aliases and throws std::invalid_argument
  // otherwise).
  template <typename E>
  Binder& Enum(const std::string& key, E* value, const char* (*to_string)(E),
               E (*from_string)(const std::string&), const std::vector<E>& values,
               const std::string& help = "") {
    config_internal::FieldSpec field = Leaf(key, help);
    for (const E v : values) field.choices.emplace_back(to_string(v));
    field.expected = "one of: " + Join(field.choices);
    field.parse = [value, from_string](const YAML::Node& node) {
      std::string name;
      if (!ConfigValue<std::string>::Parse(node, &name)) return false;
      *value = from_string(name);
      return true;
    };
    field.emit = [value, to_string](YAML::Emitter& out) {
      out << std::string(to_string(*value));
    };
    return Add(std::move(field));
  }

  // A nested section: `bind(Binder&, T*)` names its fields.
  template <typename T, typename BindFn>
  Binder& Section(const std::string& key, T* object, BindFn bind, const std::string& help = "") {
    config_internal::FieldSpec field = Leaf(key, help);
    field.build = [object, bind](config_internal::SectionSpec* spec) {
      Binder sub(spec);
      bind(sub, object);
    };
    return Add(std::move(field));
  }

  // A section that may be absent (written as `key: ~`; loading `~` clears
  // it, loading a mapping creates it from defaults and applies the keys).
  template <typename T, typename BindFn>
  Binder& Optional(const std::string& key, std::optional<T>* object, BindFn bind,
                   const std::string& help = "") {
    config_internal::FieldSpec field = Leaf(key, help);
    field.optional = true;
    field.build = [object, bind](config_internal::SectionSpec* spec) {
      Binder sub(spec);
      if (object->has_value()) {
        bind(sub, &**object);
      } else {
        // Absent: bind a scratch value only to list the keys, then drop
        // every closure, since they point into the scratch.
        T scratch;
        bind(sub, &scratch);
        for (auto& f : spec->fields) {
          f.parse = nullptr;
          f.emit = nullptr;
          f.build = nullptr;
        }
        spec->checks.clear();
      }
    };
    field.present = [object] { return object->has_value(); };
    field.engage = [object] {
      if (!object->has_value()) object->emplace();
    };
    field.reset = [object] { object->reset(); };
    return Add(std::move(field));
  }

  // A check run by Validate once every file and override is applied;
  // `check(error)` returns false and sets *error when the section is bad.
  Binder& Check(std::function<bool(std::string*)> check);
  template <typename T>
  Binder& CheckValid(const T* object) {
    return Check([object](std::string* error) { return object->IsValid(error); });
  }

 private:
  static config_internal::FieldSpec Leaf(const std::string& key, const std::string& help) {
    config_internal::FieldSpec field;
    field.key = key;
    field.help = help;
    return field;
  }
  static std::string Join(const std::vector<std::string>& names);
  Binder& Add(config_internal::FieldSpec field);

  config_internal::SectionSpec* spec_;
};

// A bound root object. Not copyable: the binding points into the object,
// which must outlive the schema.
class ConfigSchema {
 public:
  template <typename T, typename BindFn>
  ConfigSchema(T* root, BindFn bind)
      : build_([root, bind](config_internal::SectionSpec* spec) {
          Binder b(spec);
          bind(b, root);
        }) {}
  ConfigSchema(const ConfigSchema&) = delete;
  ConfigSchema& operator=(const ConfigSchema&) = delete;

  // Reads a YAML file and applies it on top of the current values. A
  // top-level `include: base.yaml` (or a list of files), relative to the
  // including file, is applied first, so the including file overrides it:
  // mappings merge key by key, lists and scalars are replaced.
  void ApplyFile(const std::string& path);
  // The same for YAML text; `name` stands for the file in messages and
  // includes are relative to `base_dir`.
  void ApplyString(const std::string& text, const std::string& name,
                   const std::string& base_dir = ".");
  // Applies a mapping (no include handling) whose nodes come from `file`.
  void Apply(const YAML::Node& mapping, const std::string& file);
  // Sets the option at a dotted path ("estimator.fastslam.num_particles") to
  // `value` (a scalar, list or mapping). An unknown path is an InputError at
  // `where` naming the path and the valid keys at the level that failed.
  void Set(const std::string& dotted_path, const YAML::Node& value, const ConfigLocation& where);
  // Whether a dotted path names a key (leaf or section).
  bool HasPath(const std::string& dotted_path) const;
  // Valid keys of the section at `dotted_path` ("" for the top level);
  // InputError-free: empty when the path is not a section.
  std::vector<std::string> Keys(const std::string& dotted_path = "") const;

  // Runs every section's checks; the first failure is an InputError naming
  // the section and, when the message names one of its keys, the file and
  // line where that key was last set.
  void Validate() const;

  // The effective config: every key with its current value, in binding
  // order, with the help text as comments.
  std::string ToYaml() const;

 private:
  void ApplySection(const config_internal::SectionSpec& spec, const YAML::Node& node,
                    const std::string& prefix, const std::string& file);
  // key_line: the line of the key, used where the value has none.
  void ApplyValue(const config_internal::FieldSpec& field, const YAML::Node& node,
                  const std::string& path, const std::string& file, int key_line);
  void ApplyFileImpl(const std::string& path, std::vector<std::string>* stack);
  void ApplyDocument(const YAML::Node& root, const std::string& file, const std::string& base_dir,
                     std::vector<std::string>* stack);
  void ValidateSection(const config_internal::SectionSpec& spec, const std::string& prefix) const;

  std::function<void(config_internal::SectionSpec*)> build_;
  std::map<std::string, ConfigLocation> origins_;  // dotted path -> where last set
  std::string main_file_;                          // the last file applied, for messages
};

}  // namespace rsslam
