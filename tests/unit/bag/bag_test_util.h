#pragma once
// Helpers for the bag tests: temporary folders, files, running the reference Python reader,
// a minimal JSON parser (for the conformance record streams) and a canonical text form of
// MCAP records shared with the Python side.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cctype>
#include <sys/wait.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include <argraph/bag/mcap.h>
#include <argraph/bag/mcap_reader.h>

namespace bagtest {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string t = (fs::temp_directory_path() / "argraph_bag_XXXXXX").string();
    char* p = ::mkdtemp(t.data());
    path_ = p ? p : "";
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (fs::path(path_) / name).string(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

inline std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(f), {});
}
inline void write_bytes(const std::string& path, std::span<const std::uint8_t> b) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}
inline void write_text(const std::string& path, const std::string& s) {
  std::ofstream f(path);
  f << s;
}

/// The Python of the build's virtual environment (with the PyPI `mcap` package), or "".
inline std::string venv_python() {
#ifdef ARGRAPH_VENV_PYTHON
  if (fs::exists(ARGRAPH_VENV_PYTHON)) return ARGRAPH_VENV_PYTHON;
#endif
  return "";
}

/// Runs a command, returns (exit status, stdout+stderr).
inline std::pair<int, std::string> run(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {-1, "popen failed"};
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

// ------------------------------------------------------------------------------------------
// Minimal JSON (objects keep insertion order).
struct Json {
  enum Kind { kNull, kBool, kNumber, kString, kArray, kObject } kind = kNull;
  std::string str;  // string or number text
  bool b = false;
  std::vector<Json> arr;
  std::vector<std::pair<std::string, Json>> obj;
  const Json* get(const std::string& k) const {
    for (const auto& [key, v] : obj) {
      if (key == k) return &v;
    }
    return nullptr;
  }
};

class JsonParser {
 public:
  explicit JsonParser(const std::string& s) : s_(s) {}
  bool parse(Json* out) {
    ws();
    if (!value(out)) return false;
    ws();
    return i_ == s_.size();
  }

 private:
  void ws() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  bool lit(const char* w) {
    const std::size_t n = std::strlen(w);
    if (s_.compare(i_, n, w) != 0) return false;
    i_ += n;
    return true;
  }
  bool string(std::string* out) {
    if (s_[i_] != '"') return false;
    ++i_;
    while (i_ < s_.size() && s_[i_] != '"') {
      if (s_[i_] == '\\') {
        ++i_;
        if (i_ >= s_.size()) return false;
        const char c = s_[i_];
        if (c == 'n') *out += '\n';
        else if (c == 't') *out += '\t';
        else if (c == 'r') *out += '\r';
        else if (c == 'b') *out += '\b';
        else if (c == 'f') *out += '\f';
        else if (c == 'u') {
          if (i_ + 4 >= s_.size()) return false;
          const unsigned cp = unsigned(std::stoul(s_.substr(i_ + 1, 4), nullptr, 16));
          i_ += 4;
          if (cp < 0x80) {
            *out += char(cp);
          } else if (cp < 0x800) {
            *out += char(0xC0 | (cp >> 6));
            *out += char(0x80 | (cp & 0x3F));
          } else {
            *out += char(0xE0 | (cp >> 12));
            *out += char(0x80 | ((cp >> 6) & 0x3F));
            *out += char(0x80 | (cp & 0x3F));
          }
        } else *out += c;
        ++i_;
      } else {
        *out += s_[i_++];
      }
    }
    if (i_ >= s_.size()) return false;
    ++i_;
    return true;
  }
  bool value(Json* v) {
    if (i_ >= s_.size()) return false;
    const char c = s_[i_];
    if (c == '{') {
      v->kind = Json::kObject;
      ++i_;
      ws();
      if (s_[i_] == '}') return ++i_, true;
      for (;;) {
        ws();
        std::string k;
        if (!string(&k)) return false;
        ws();
        if (s_[i_++] != ':') return false;
        ws();
        Json x;
        if (!value(&x)) return false;
        v->obj.emplace_back(std::move(k), std::move(x));
        ws();
        if (s_[i_] == ',') { ++i_; continue; }
        if (s_[i_] == '}') { ++i_; return true; }
        return false;
      }
    }
    if (c == '[') {
      v->kind = Json::kArray;
      ++i_;
      ws();
      if (s_[i_] == ']') return ++i_, true;
      for (;;) {
        ws();
        Json x;
        if (!value(&x)) return false;
        v->arr.push_back(std::move(x));
        ws();
        if (s_[i_] == ',') { ++i_; continue; }
        if (s_[i_] == ']') { ++i_; return true; }
        return false;
      }
    }
    if (c == '"') {
      v->kind = Json::kString;
      return string(&v->str);
    }
    if (lit("true")) { v->kind = Json::kBool; v->b = true; return true; }
    if (lit("false")) { v->kind = Json::kBool; return true; }
    if (lit("null")) { v->kind = Json::kNull; return true; }
    v->kind = Json::kNumber;
    const std::size_t st = i_;
    while (i_ < s_.size() && (std::isdigit(static_cast<unsigned char>(s_[i_])) || s_[i_] == '-' ||
                              s_[i_] == '+' || s_[i_] == '.' || s_[i_] == 'e' || s_[i_] == 'E')) {
      ++i_;
    }
    v->str = s_.substr(st, i_ - st);
    return i_ > st;
  }
  const std::string& s_;
  std::size_t i_ = 0;
};

inline bool parse_json_file(const std::string& path, Json* out) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  return JsonParser(text).parse(out);
}

// ------------------------------------------------------------------------------------------
// Canonical text of a record, as in the conformance JSON: Type|field=value|... with fields
// sorted by name, integers in decimal, bytes as [1,2,3] and maps as {k:v,...} sorted by key.
inline std::string bytes_text(std::span<const std::uint8_t> b) {
  std::string o = "[";
  for (std::size_t i = 0; i < b.size(); ++i) {
    if (i) o += ',';
    o += std::to_string(b[i]);
  }
  return o + "]";
}
template <class Pairs>
std::string map_text(const Pairs& kv) {
  std::map<std::string, std::string> m;
  for (const auto& [k, v] : kv) {
    if constexpr (std::is_integral_v<std::decay_t<decltype(k)>>) {
      m[std::to_string(k)] = std::to_string(v);
    } else {
      m[k] = v;
    }
  }
  std::string o = "{";
  bool first = true;
  for (const auto& [k, v] : m) {
    if (!first) o += ',';
    o += k + ":" + v;
    first = false;
  }
  return o + "}";
}

/// "" for records the conformance streams leave out (Chunk, MessageIndex).
inline std::string canonical(const argraph::bag::mcap::Record& rec) {
  using namespace argraph::bag::mcap;
  std::map<std::string, std::string> f;
  std::string type;
  auto n = [](auto x) { return std::to_string(x); };
  std::visit(
      [&](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, Header>) {
          type = "Header"; f["library"] = r.library; f["profile"] = r.profile;
        } else if constexpr (std::is_same_v<T, Footer>) {
          type = "Footer"; f["summary_crc"] = n(r.summary_crc);
          f["summary_offset_start"] = n(r.summary_offset_start); f["summary_start"] = n(r.summary_start);
        } else if constexpr (std::is_same_v<T, Schema>) {
          type = "Schema"; f["data"] = bytes_text(r.data); f["encoding"] = r.encoding;
          f["id"] = n(r.id); f["name"] = r.name;
        } else if constexpr (std::is_same_v<T, Channel>) {
          type = "Channel"; f["id"] = n(r.id); f["message_encoding"] = r.message_encoding;
          f["metadata"] = map_text(r.metadata); f["schema_id"] = n(r.schema_id); f["topic"] = r.topic;
        } else if constexpr (std::is_same_v<T, Message>) {
          type = "Message"; f["channel_id"] = n(r.channel_id); f["data"] = bytes_text(r.data);
          f["log_time"] = n(r.log_time_ns); f["publish_time"] = n(r.publish_time_ns);
          f["sequence"] = n(r.sequence);
        } else if constexpr (std::is_same_v<T, ChunkIndex>) {
          type = "ChunkIndex"; f["chunk_length"] = n(r.chunk_length);
          f["chunk_start_offset"] = n(r.chunk_start_offset); f["compressed_size"] = n(r.compressed_size);
          f["compression"] = r.compression; f["message_end_time"] = n(r.message_end_time_ns);
          f["message_index_length"] = n(r.message_index_length);
          f["message_index_offsets"] = map_text(r.message_index_offsets);
          f["message_start_time"] = n(r.message_start_time_ns); f["uncompressed_size"] = n(r.uncompressed_size);
        } else if constexpr (std::is_same_v<T, Attachment>) {
          type = "Attachment"; f["create_time"] = n(r.create_time_ns); f["data"] = bytes_text(r.data);
          f["log_time"] = n(r.log_time_ns); f["media_type"] = r.media_type; f["name"] = r.name;
        } else if constexpr (std::is_same_v<T, AttachmentIndex>) {
          type = "AttachmentIndex"; f["create_time"] = n(r.create_time_ns); f["data_size"] = n(r.data_size);
          f["length"] = n(r.length); f["log_time"] = n(r.log_time_ns); f["media_type"] = r.media_type;
          f["name"] = r.name; f["offset"] = n(r.offset);
        } else if constexpr (std::is_same_v<T, Statistics>) {
          type = "Statistics"; f["attachment_count"] = n(r.attachment_count);
          f["channel_count"] = n(r.channel_count);
          f["channel_message_counts"] = map_text(r.channel_message_counts);
          f["chunk_count"] = n(r.chunk_count); f["message_count"] = n(r.message_count);
          f["message_end_time"] = n(r.message_end_time_ns); f["message_start_time"] = n(r.message_start_time_ns);
          f["metadata_count"] = n(r.metadata_count); f["schema_count"] = n(r.schema_count);
        } else if constexpr (std::is_same_v<T, Metadata>) {
          type = "Metadata"; f["metadata"] = map_text(r.metadata); f["name"] = r.name;
        } else if constexpr (std::is_same_v<T, MetadataIndex>) {
          type = "MetadataIndex"; f["length"] = n(r.length); f["name"] = r.name; f["offset"] = n(r.offset);
        } else if constexpr (std::is_same_v<T, SummaryOffset>) {
          type = "SummaryOffset"; f["group_length"] = n(r.group_length);
          f["group_opcode"] = n(r.group_opcode); f["group_start"] = n(r.group_start);
        } else if constexpr (std::is_same_v<T, DataEnd>) {
          type = "DataEnd"; f["data_section_crc"] = n(r.data_section_crc);
        } else if constexpr (std::is_same_v<T, UnknownRecord>) {
          type = "Unknown" + n(r.opcode); f["data"] = bytes_text(r.data);
        }
      },
      rec);
  if (type.empty()) return "";
  std::string o = type;
  for (const auto& [k, v] : f) o += "|" + k + "=" + v;
  return o;
}

/// Canonical text of a conformance JSON record {"type":..., "fields":[[name, value], ...]}.
inline std::string canonical(const Json& rec) {
  std::map<std::string, std::string> f;
  for (const Json& kv : rec.get("fields")->arr) {
    const std::string& name = kv.arr[0].str;
    const Json& v = kv.arr[1];
    if (v.kind == Json::kArray) {
      std::string o = "[";
      for (std::size_t i = 0; i < v.arr.size(); ++i) {
        if (i) o += ',';
        o += v.arr[i].str;
      }
      f[name] = o + "]";
    } else if (v.kind == Json::kObject) {
      std::map<std::string, std::string> m;
      for (const auto& [k, x] : v.obj) m[k] = x.str;
      std::string o = "{";
      bool first = true;
      for (const auto& [k, x] : m) {
        if (!first) o += ',';
        o += k + ":" + x;
        first = false;
      }
      f[name] = o + "}";
    } else {
      f[name] = v.str;
    }
  }
  std::string o = rec.get("type")->str;
  for (const auto& [k, v] : f) o += "|" + k + "=" + v;
  return o;
}

/// Every record of a file (or bytes) in stream order, canonical, Chunk/MessageIndex left out.
inline std::vector<std::string> canonical_stream(argraph::bag::StreamReader& r,
                                                 std::string* error = nullptr) {
  std::vector<std::string> out;
  for (;;) {
    auto x = r.next();
    if (!x) {
      if (error) *error = x.error().message;
      break;
    }
    if (!*x) break;
    std::string c = canonical((*x)->record);
    if (!c.empty()) out.push_back(std::move(c));
  }
  return out;
}

// n bytes for message i, partly compressible: runs of a slow ramp, then xorshift noise,
// in every 64-byte stretch.
inline std::vector<std::uint8_t> pseudo_payload(std::size_t n, int i) {
  std::vector<std::uint8_t> d(n);
  std::uint32_t x = 2463534242u + std::uint32_t(i);
  for (std::size_t k = 0; k < d.size(); ++k) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    d[k] = std::uint8_t(k % 64 < 40 ? k / 7 + std::size_t(i) : x);
  }
  return d;
}

// What the stream reader gives (chunk CRCs and the data-section CRC checked), in file order:
// "M topic seq size crc" per message, "A name" per attachment, "D name" per metadata record,
// with the file offset of each (of its chunk, for messages).
struct StreamSeen {
  std::vector<std::string> records;
  std::vector<std::uint64_t> at;
};

inline StreamSeen stream_read(const std::string& path) {
  StreamSeen s;
  auto sr = argraph::bag::StreamReader::open(path);
  EXPECT_TRUE(sr) << sr.error().message;
  if (!sr) return s;
  namespace mcap = argraph::bag::mcap;
  std::map<std::uint16_t, std::string> topics;
  for (;;) {
    auto r = sr->next();
    EXPECT_TRUE(r) << r.error().message;
    if (!r || !*r) break;
    const auto& rec = (*r)->record;
    std::string line;
    if (auto* c = std::get_if<mcap::Channel>(&rec)) topics[c->id] = c->topic;
    if (auto* m = std::get_if<mcap::Message>(&rec)) {
      line = "M " + topics[m->channel_id] + " " + std::to_string(m->sequence) + " " +
             std::to_string(m->data.size()) + " " + std::to_string(mcap::crc32(m->data));
    }
    if (auto* a = std::get_if<mcap::Attachment>(&rec)) line = "A " + a->name;
    if (auto* d = std::get_if<mcap::Metadata>(&rec)) line = "D " + d->name;
    if (line.empty()) continue;
    s.records.push_back(line);
    s.at.push_back((*r)->offset);
  }
  return s;
}

// Runs the PyPI `mcap` reader on `path` (tests/unit/bag/mcap_check.py dump: every CRC
// validated) and expects it to succeed and its i-th message line to carry the size and CRC
// of payload(i). Returns the number of message lines (-1 when the reader failed) and, in
// *text, what it printed.
template <typename Payload>
int python_dump_messages(const std::string& path, Payload&& payload, std::string* text = nullptr) {
  const auto [rc, out] = run(venv_python() + " " + ARGRAPH_SOURCE_DIR +
                             "/tests/unit/bag/mcap_check.py dump '" + path + "'");
  if (text) *text = out;
  EXPECT_EQ(rc, 0) << out.substr(0, 3000);
  if (rc != 0) return -1;
  int messages = 0;
  std::istringstream in(out);
  for (std::string l; std::getline(in, l);) {
    if (l.rfind("M ", 0) != 0) continue;
    const auto d = payload(messages);
    EXPECT_NE(l.find(" " + std::to_string(d.size()) + " " +
                     std::to_string(argraph::bag::mcap::crc32(d))),
              std::string::npos)
        << l;
    ++messages;
  }
  return messages;
}

}  // namespace bagtest

