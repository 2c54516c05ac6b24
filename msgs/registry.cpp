#include <algorithm>
#include <vector>

#include <argraph/msgs/types.h>

namespace argraph::msgs {

extern const TypeInfo* const kAllTypes[];
extern const std::size_t kAllTypesCount;

std::span<const TypeInfo* const> all_types() {
  static const std::vector<const TypeInfo*> sorted = [] {
    std::vector<const TypeInfo*> v(kAllTypes, kAllTypes + kAllTypesCount);
    std::sort(v.begin(), v.end(), [](auto* a, auto* b) { return a->name < b->name; });
    return v;
  }();
  return sorted;
}

const TypeInfo* find_type(std::string_view name) {
  for (const TypeInfo* t : all_types()) {
    if (t->name == name) return t;
  }
  return nullptr;
}

}  // namespace argraph::msgs
