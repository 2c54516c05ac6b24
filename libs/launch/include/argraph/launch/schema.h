#pragma once
// Parameter schemas: what a node executable prints with --params-schema, e.g.
//   {"node":"relay","params":[{"name":"rate","type":"int","default":30,"min":1,"max":240,
//                              "doc":"frames per second"}]}
// and the checks of launch-file parameter values against them.
//
// Thread-safety: reentrant. Errors: Result<T, SchemaError> with a message naming the input.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <argraph/core/expected.h>

namespace argraph::launch {

enum class ParamType { kBool, kInt, kDouble, kString, kIntList, kDoubleList, kStringList };

/// "bool", "int", "double", "string", "int_list", "double_list", "string_list".
std::string_view param_type_name(ParamType type);
/// The inverse of param_type_name; nullopt for an unknown name.
std::optional<ParamType> param_type_from_name(std::string_view name);
/// True for the *_list types.
bool is_list(ParamType type);

/// One declared parameter of a node.
struct ParamSpec {
  std::string name;
  ParamType type = ParamType::kString;
  std::string default_value;  // as printed in the schema ("" when none)
  std::optional<double> min;  // inclusive bounds for numbers (and list elements)
  std::optional<double> max;
  std::vector<std::string> choices;  // allowed values of a string parameter (empty: any)
  std::string doc;
};

/// Every parameter an executable accepts.
struct NodeSchema {
  std::string node;
  std::vector<ParamSpec> params;
  /// The parameter called `name`, or nullptr. The pointer lives as long as this schema.
  const ParamSpec* find(std::string_view name) const;
  /// "a, b, c" (sorted), for messages.
  std::string names() const;
};

enum class SchemaError {
  kInvalid,  // the text is not a valid schema
  kSystem,   // the executable could not be run
  kFailed,   // it exited non-zero or was killed
  kTimeout,  // it did not finish in time
};

/// Parses the JSON printed by --params-schema.
Result<NodeSchema, SchemaError> parse_node_schema(std::string_view json);

/// Runs `exec_path --params-schema` (stdin /dev/null, stderr captured for the message) and
/// parses its stdout. Kills it after timeout_s.
Result<NodeSchema, SchemaError> probe_schema(const std::string& exec_path, double timeout_s);

/// Checks one scalar text against a scalar type (bool/int/double/string) and the bounds of
/// `spec` (the element type for lists) and its choices (strings). Returns the normalised
/// text, or an error message "expected int, got 'x'" / "5000 is out of range (expected
/// 1 <= rate <= 100)" / "expected one of: a, b, got 'c'".
Result<std::string, SchemaError> check_scalar(const ParamSpec& spec, ParamType scalar_type,
                                              const std::string& text);

/// The element type of a list type (kInt for kIntList, ...); the type itself otherwise.
ParamType element_type(ParamType type);

}  // namespace argraph::launch
