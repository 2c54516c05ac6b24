#include <argraph/node/reflect.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include <flatbuffers/idl.h>
#include <flatbuffers/reflection.h>
#include <fmt/format.h>

#include <argraph/node/params.h>

namespace argraph::node {
namespace {

using reflection::BaseType;

// The registry's schemas are byte arrays without alignment guarantees: copy them.
struct AlignedSchema {
  std::vector<std::uint64_t> words;
  const reflection::Schema* schema = nullptr;
};

NodeResult<AlignedSchema> load_schema(const msgs::TypeInfo& type) {
  AlignedSchema s;
  s.words.resize((type.bfbs.size() + 7) / 8);
  std::memcpy(s.words.data(), type.bfbs.data(), type.bfbs.size());
  flatbuffers::Verifier v(reinterpret_cast<const std::uint8_t*>(s.words.data()), type.bfbs.size());
  if (!reflection::VerifySchemaBuffer(v))
    return fail(Error::kUnknownType, fmt::format("binary schema of {} is invalid", type.name));
  s.schema = reflection::GetSchema(s.words.data());
  if (!s.schema->root_table())
    return fail(Error::kUnknownType, fmt::format("binary schema of {} has no root", type.name));
  return s;
}

std::string float_json(double v, bool is_float) {
  if (std::isnan(v)) return "\"nan\"";
  if (std::isinf(v)) return v > 0 ? "\"inf\"" : "\"-inf\"";
  return is_float ? fmt::format("{}", float(v)) : fmt::format("{}", v);
}

class JsonWriter {
 public:
  JsonWriter(const reflection::Schema& schema, const JsonOptions& options)
      : schema_(schema), options_(options) {}

  void table(const reflection::Object& obj, const flatbuffers::Table& t, int depth) {
    out_ += '{';
    bool first = true;
    for (const reflection::Field* f : fields_in_order(obj)) {
      BaseType bt = f->type()->base_type();
      if (bt == BaseType::UType) continue;  // printed with its union
      if (!flatbuffers::IsScalar(bt) && !t.GetAddressOf(f->offset())) continue;
      if (f->deprecated()) continue;
      key(f->name()->str(), first, depth + 1);
      field(*f, t, depth + 1);
    }
    close('}', first, depth);
  }

  std::string take() { return std::move(out_); }

 private:
  std::vector<const reflection::Field*> fields_in_order(const reflection::Object& obj) {
    std::vector<const reflection::Field*> fs(obj.fields()->begin(), obj.fields()->end());
    std::sort(fs.begin(), fs.end(), [](auto* a, auto* b) { return a->id() < b->id(); });
    return fs;
  }

  void newline(int depth) {
    if (options_.indent <= 0) return;
    out_ += '\n';
    out_.append(std::size_t(depth * options_.indent), ' ');
  }
  void key(const std::string& name, bool& first, int depth) {
    if (!first) out_ += ',';
    first = false;
    newline(depth);
    out_ += json_quote(name);
    out_ += options_.indent > 0 ? ": " : ":";
  }
  void close(char c, bool empty, int depth) {
    if (!empty) newline(depth);
    out_ += c;
  }

  void scalar(BaseType bt, int type_index, const std::uint8_t* p, std::int64_t def_i,
              double def_f) {
    if (flatbuffers::IsFloat(bt)) {
      out_ += float_json(p ? flatbuffers::GetAnyValueF(bt, p) : def_f, bt == BaseType::Float);
      return;
    }
    std::int64_t v = p ? flatbuffers::GetAnyValueI(bt, p) : def_i;
    if (bt == BaseType::Bool) {
      out_ += v ? "true" : "false";
      return;
    }
    if (type_index >= 0 && schema_.enums() && std::size_t(type_index) < schema_.enums()->size()) {
      const reflection::Enum* e = schema_.enums()->Get(type_index);
      for (const reflection::EnumVal* ev : *e->values()) {
        if (ev->value() == v) {
          out_ += json_quote(ev->name()->str());
          return;
        }
      }
    }
    if (bt == BaseType::ULong) {
      out_ += std::to_string(std::uint64_t(v));
    } else {
      out_ += std::to_string(v);
    }
  }

  void field(const reflection::Field& f, const flatbuffers::Table& t, int depth) {
    const reflection::Type& type = *f.type();
    BaseType bt = type.base_type();
    if (flatbuffers::IsScalar(bt)) {
      scalar(bt, type.index(), t.GetAddressOf(f.offset()), f.default_integer(), f.default_real());
      return;
    }
    switch (bt) {
      case BaseType::String: out_ += json_quote(flatbuffers::GetFieldS(t, f)->str()); return;
      case BaseType::Obj: {
        const reflection::Object* obj = schema_.objects()->Get(type.index());
        if (obj->is_struct()) {
          strct(*obj, t.GetStruct<const std::uint8_t*>(f.offset()), depth);
        } else {
          table(*obj, *flatbuffers::GetFieldT(t, f), depth);
        }
        return;
      }
      case BaseType::Vector: vector(type, *flatbuffers::GetFieldAnyV(t, f), depth); return;
      default: out_ += "\"<unsupported>\""; return;
    }
  }

  void strct(const reflection::Object& obj, const std::uint8_t* p, int depth) {
    out_ += '{';
    bool first = true;
    for (const reflection::Field* f : fields_in_order(obj)) {
      key(f->name()->str(), first, depth + 1);
      BaseType bt = f->type()->base_type();
      const std::uint8_t* fp = p + f->offset();
      if (flatbuffers::IsScalar(bt)) {
        scalar(bt, f->type()->index(), fp, 0, 0);
      } else if (bt == BaseType::Obj) {
        strct(*schema_.objects()->Get(f->type()->index()), fp, depth + 1);
      } else {
        out_ += "\"<array>\"";
      }
    }
    close('}', first, depth);
  }

  void vector(const reflection::Type& type, const flatbuffers::VectorOfAny& v, int depth) {
    BaseType et = type.element();
    std::size_t n = v.size();
    if (flatbuffers::IsScalar(et) && n > options_.max_elements) {
      bool bytes = et == BaseType::UByte || et == BaseType::Byte;
      out_ += fmt::format("\"<{} {}>\"", n, bytes ? "bytes" : "elements");
      return;
    }
    out_ += '[';
    const reflection::Object* obj = et == BaseType::Obj ? schema_.objects()->Get(type.index())
                                                        : nullptr;
    bool compact = flatbuffers::IsScalar(et);
    for (std::size_t i = 0; i < n; ++i) {
      if (i) out_ += ',';
      if (!compact) newline(depth + 1);
      if (flatbuffers::IsScalar(et)) {
        scalar(et, type.index(), v.Data() + flatbuffers::GetTypeSize(et) * i, 0, 0);
      } else if (et == BaseType::String) {
        out_ += json_quote(
            flatbuffers::GetAnyVectorElemPointer<const flatbuffers::String>(&v, flatbuffers::uoffset_t(i))->str());
      } else if (obj && obj->is_struct()) {
        strct(*obj, v.Data() + std::size_t(obj->bytesize()) * i, depth + 1);
      } else if (obj) {
        table(*obj, *flatbuffers::GetAnyVectorElemPointer<const flatbuffers::Table>(&v, flatbuffers::uoffset_t(i)),
              depth + 1);
      } else {
        out_ += "null";
      }
    }
    if (!compact && n) newline(depth);
    out_ += ']';
  }

  const reflection::Schema& schema_;
  const JsonOptions& options_;
  std::string out_;
};

}  // namespace

NodeResult<void> verify_message(const msgs::TypeInfo& type, std::span<const std::byte> bytes) {
  auto s = load_schema(type);
  if (!s) return fail(s.error().code, s.error().message);
  std::vector<std::uint64_t> aligned((bytes.size() + 7) / 8);
  if (!bytes.empty()) std::memcpy(aligned.data(), bytes.data(), bytes.size());
  const auto* p = reinterpret_cast<const std::uint8_t*>(aligned.data());
  if (bytes.size() < sizeof(flatbuffers::uoffset_t) ||
      !flatbuffers::Verify(*s->schema, *s->schema->root_table(), p, bytes.size()))
    return fail(Error::kMalformed,
                fmt::format("{} bytes are not a valid {}", bytes.size(), type.name));
  return {};
}

NodeResult<std::string> message_to_json(const msgs::TypeInfo& type,
                                        std::span<const std::byte> bytes,
                                        const JsonOptions& options) {
  auto s = load_schema(type);
  if (!s) return fail(s.error().code, s.error().message);
  std::vector<std::uint64_t> aligned((bytes.size() + 7) / 8);
  if (!bytes.empty()) std::memcpy(aligned.data(), bytes.data(), bytes.size());
  const auto* p = reinterpret_cast<const std::uint8_t*>(aligned.data());
  if (bytes.size() < sizeof(flatbuffers::uoffset_t) ||
      !flatbuffers::Verify(*s->schema, *s->schema->root_table(), p, bytes.size()))
    return fail(Error::kMalformed,
                fmt::format("{} bytes are not a valid {}", bytes.size(), type.name));
  JsonWriter w(*s->schema, options);
  w.table(*s->schema->root_table(), *flatbuffers::GetAnyRoot(p), 0);
  return w.take();
}

NodeResult<std::vector<std::uint8_t>> message_from_json(const msgs::TypeInfo& type,
                                                        std::string_view json) {
  auto s = load_schema(type);
  if (!s) return fail(s.error().code, s.error().message);
  flatbuffers::Parser parser;
  if (!parser.Deserialize(reinterpret_cast<const std::uint8_t*>(s->words.data()),
                          type.bfbs.size()))
    return fail(Error::kUnknownType, fmt::format("cannot load the schema of {}", type.name));
  std::string text(json);
  if (!parser.ParseJson(text.c_str()))
    return fail(Error::kMalformed,
                fmt::format("JSON is not a valid {}: {}", type.name, parser.error_));
  const std::uint8_t* p = parser.builder_.GetBufferPointer();
  return std::vector<std::uint8_t>(p, p + parser.builder_.GetSize());
}

}  // namespace argraph::node
