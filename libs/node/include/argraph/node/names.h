#pragma once
// Node and topic names: namespaces, private names and remapping (as in ROS).
//
//   absolute   "/camera/left/image"   used as is
//   relative   "image"                 put under the node's namespace: "/ns/image"
//   private    "~/debug" or "~debug"   put under the node's full name: "/ns/node/debug"
// Remap rules `from:=to` are resolved the same way (relative to the node's namespace) and
// replace a resolved topic equal to the resolved `from` by the resolved `to`; the first
// matching rule wins. A valid name has segments of [A-Za-z0-9_], no empty segment and no
// trailing '/'.
//
// Thread-safety: value types and pure functions.

#include <string>
#include <string_view>
#include <vector>

#include <argraph/node/error.h>

namespace argraph::node {

struct Remap {
  std::string from;
  std::string to;
};

/// Parses "from:=to". Fails with kInvalidArgument naming the rule.
NodeResult<Remap> parse_remap(std::string_view rule);

/// Normalises a namespace: "" and "/" give "/"; "cam" and "/cam/" give "/cam". Fails on
/// invalid characters.
NodeResult<std::string> normalize_namespace(std::string_view ns);

/// Checks a node name (one segment of [A-Za-z0-9_], not starting with a digit).
NodeResult<void> check_node_name(std::string_view name);

/// The node's fully qualified name: "/relay" or "/cam/relay". ns must be normalised.
std::string fully_qualified(std::string_view ns, std::string_view node_name);

/// Resolves a topic name for a node in namespace `ns` (normalised) called `node_name`,
/// without remapping.
NodeResult<std::string> resolve_name(std::string_view name, std::string_view ns,
                                     std::string_view node_name);

/// Resolves a topic and applies the first matching remap rule.
NodeResult<std::string> resolve_topic(std::string_view name, std::string_view ns,
                                      std::string_view node_name,
                                      const std::vector<Remap>& remaps);

}  // namespace argraph::node
