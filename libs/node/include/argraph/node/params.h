#pragma once
// Typed node parameters: declared in code with a type, a default, an optional range and a
// one-line doc; set from the command line (`--param name=value`) and from launch files;
// listed by `--help` and printed as JSON by `--params-schema`.
//
// Value syntax of `--param name=value` (what launch files must pass):
//   bool          true|false|1|0|yes|no|on|off
//   int           a decimal integer (64-bit), e.g. -3
//   double        a decimal or exponent number, e.g. 0.5, 1e-3 (also an integer)
//   string        the text as is (quotes are kept: "a" is the 3 characters "a")
//   *_list        elements separated by commas, optionally inside [ ]: [1,2,3] or 1,2,3;
//                 string elements may be double-quoted JSON strings to hold commas or
//                 spaces: ["a,b", "c"]; [] is the empty list
//
// --params-schema CONTRACT (used by `argraph launch` to validate launch files), one JSON
// object on stdout:
//   {"node":"<exec name>","params":[{"name":"delay_ms","type":"int","default":0,
//     "min":0,"max":10000,"doc":"..."}, ...]}
// type is one of bool|int|double|string|int_list|double_list|string_list; default is a JSON
// value of that type; min/max are numbers or null (no bound) and apply to each element of
// numeric lists; string parameters with a fixed set of values add "choices":[...].
//
// Thread-safety: a Params object is a value; const methods may be called concurrently.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <argraph/node/error.h>

namespace argraph::node {

enum class ParamType { kBool, kInt, kDouble, kString, kIntList, kDoubleList, kStringList };

/// "bool", "int", "double", "string", "int_list", "double_list", "string_list".
const char* to_string(ParamType type);

/// A parameter value; the variant index equals the ParamType's value.
using ParamValue = std::variant<bool, std::int64_t, double, std::string, std::vector<std::int64_t>,
                                std::vector<double>, std::vector<std::string>>;

/// Inclusive bounds of a numeric parameter (each element of a numeric list). Unset = open.
struct Range {
  std::optional<double> min;
  std::optional<double> max;
  static Range at_least(double v) { return {v, std::nullopt}; }
  static Range at_most(double v) { return {std::nullopt, v}; }
};

/// One declared parameter.
struct ParamSpec {
  std::string name;  // [A-Za-z_][A-Za-z0-9_.]*
  ParamType type = ParamType::kBool;
  ParamValue default_value;
  Range range;                       // numeric types only
  std::vector<std::string> choices;  // string type only; empty = any string
  std::string doc;                   // one line
};

/// The declared parameters of a node and their current values.
class Params {
 public:
  /// Declaration helpers. A bad declaration (duplicate or invalid name, default outside its
  /// range or choices) is a bug of the node: it is recorded and reported by
  /// declaration_error(), which parse_command_line() turns into an error.
  Params& declare_bool(std::string name, bool def, std::string doc);
  Params& declare_int(std::string name, std::int64_t def, std::string doc, Range range = {});
  Params& declare_double(std::string name, double def, std::string doc, Range range = {});
  Params& declare_string(std::string name, std::string def, std::string doc,
                         std::vector<std::string> choices = {});
  Params& declare_int_list(std::string name, std::vector<std::int64_t> def, std::string doc,
                           Range range = {});
  Params& declare_double_list(std::string name, std::vector<double> def, std::string doc,
                              Range range = {});
  Params& declare_string_list(std::string name, std::vector<std::string> def, std::string doc);
  /// Declares a fully described parameter; fails (and records the error) on a bad spec.
  NodeResult<void> declare(ParamSpec spec);

  /// The first declaration error, empty when every declaration was valid.
  const std::string& declaration_error() const { return declaration_error_; }

  bool has(std::string_view name) const;
  const ParamSpec* spec(std::string_view name) const;
  const std::vector<ParamSpec>& specs() const { return specs_; }

  /// Sets a value from its text form (see the syntax above). Fails with kUnknownParam for an
  /// undeclared name and kBadParam for an ill-typed or out-of-range value; the value is then
  /// unchanged.
  NodeResult<void> set_from_string(std::string_view name, std::string_view text);
  /// Sets a typed value (an int is accepted for a double parameter).
  NodeResult<void> set(std::string_view name, ParamValue value);
  /// True when the value was set (not left at its default).
  bool is_set(std::string_view name) const;

  /// Typed getters. Asking for an undeclared name or the wrong type is a bug: it aborts with
  /// a message naming the parameter.
  bool get_bool(std::string_view name) const;
  std::int64_t get_int(std::string_view name) const;
  double get_double(std::string_view name) const;
  const std::string& get_string(std::string_view name) const;
  const std::vector<std::int64_t>& get_int_list(std::string_view name) const;
  const std::vector<double>& get_double_list(std::string_view name) const;
  const std::vector<std::string>& get_string_list(std::string_view name) const;
  const ParamValue& get(std::string_view name) const;

  /// Human-readable listing for --help: one entry per parameter with type, default, range
  /// and doc.
  std::string help_text() const;
  /// The --params-schema JSON document (see the contract above), without a trailing newline.
  std::string schema_json(std::string_view node_exec) const;

 private:
  std::size_t index_of(std::string_view name) const;  // npos when absent
  const ParamValue& checked(std::string_view name, ParamType type) const;

  std::vector<ParamSpec> specs_;
  std::vector<ParamValue> values_;
  std::vector<bool> set_;
  std::string declaration_error_;
};

/// Parses a value of the given type from its text form (used by Params and by tools).
NodeResult<ParamValue> parse_param_value(ParamType type, std::string_view text);
/// Formats a value in the --param syntax (lists in brackets, strings of lists quoted).
std::string format_param_value(const ParamValue& value);
/// Formats a value as JSON.
std::string param_value_json(const ParamValue& value);
/// Quotes and escapes a string for JSON.
std::string json_quote(std::string_view text);

}  // namespace argraph::node
