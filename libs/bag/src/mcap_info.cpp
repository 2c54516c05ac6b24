// info() and recover().
#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <map>

#include <argraph/bag/mcap_reader.h>

namespace argraph::bag {

BagResult<Info> info(const std::string& path, const ReaderOptions& options) {
  auto sr = StreamReader::open(path, options);
  if (!sr) return unexpected(sr.error());
  Info in;
  in.path = path;
  in.file_bytes = sr->size();
  std::map<std::uint16_t, mcap::Schema> schemas;
  std::map<std::uint16_t, ChannelInfo> channels;
  std::uint64_t last_chunk_offset = ~std::uint64_t(0);
  bool data_end = false;
  for (;;) {
    auto r = sr->next();
    if (!r) {
      in.damage = r.error().message;
      break;
    }
    if (!*r) break;
    RecordView& v = **r;
    if (v.in_chunk && v.offset != last_chunk_offset) {
      last_chunk_offset = v.offset;
      if (const auto* c = sr->last_chunk()) {
        auto& cs = in.compression[c->compression];
        cs.chunks++;
        cs.compressed_bytes += c->compressed_size;
        cs.uncompressed_bytes += c->uncompressed_size;
        in.chunk_count++;
      }
    }
    std::visit(
        [&](auto& x) {
          using T = std::decay_t<decltype(x)>;
          if constexpr (std::is_same_v<T, mcap::Header>) {
            in.profile = x.profile;
            in.library = x.library;
          } else if constexpr (std::is_same_v<T, mcap::Schema>) {
            schemas.emplace(x.id, x);
          } else if constexpr (std::is_same_v<T, mcap::Channel>) {
            if (!channels.count(x.id)) {
              ChannelInfo ci;
              ci.id = x.id;
              ci.topic = x.topic;
              ci.message_encoding = x.message_encoding;
              ci.metadata = x.metadata;
              if (auto it = schemas.find(x.schema_id); it != schemas.end()) {
                ci.schema_name = it->second.name;
              }
              channels.emplace(x.id, std::move(ci));
            }
          } else if constexpr (std::is_same_v<T, mcap::Message>) {
            auto& ci = channels[x.channel_id];
            ci.id = x.channel_id;
            if (ci.message_count == 0 || x.log_time_ns < ci.first_log_time_ns) {
              ci.first_log_time_ns = x.log_time_ns;
            }
            if (ci.message_count == 0 || x.log_time_ns > ci.last_log_time_ns) {
              ci.last_log_time_ns = x.log_time_ns;
            }
            ci.message_count++;
            ci.message_bytes += x.data.size();
            if (in.message_count == 0 || x.log_time_ns < in.start_ns) in.start_ns = x.log_time_ns;
            if (in.message_count == 0 || x.log_time_ns > in.end_ns) in.end_ns = x.log_time_ns;
            in.message_count++;
          } else if constexpr (std::is_same_v<T, mcap::Attachment>) {
            if (!data_end) in.attachment_count++;
          } else if constexpr (std::is_same_v<T, mcap::Metadata>) {
            if (!data_end) in.metadata_count++;
          } else if constexpr (std::is_same_v<T, mcap::DataEnd>) {
            data_end = true;
          } else if constexpr (std::is_same_v<T, mcap::Footer>) {
            in.has_summary = x.summary_start != 0;
          }
        },
        v.record);
  }
  in.duration_s = in.message_count ? double(in.end_ns - in.start_ns) * 1e-9 : 0.0;
  for (auto& [id, ci] : channels) {
    if (ci.message_count >= 2 && ci.last_log_time_ns > ci.first_log_time_ns) {
      ci.frequency_hz = double(ci.message_count - 1) /
                        (double(ci.last_log_time_ns - ci.first_log_time_ns) * 1e-9);
    }
    in.channels.push_back(ci);
  }
  return in;
}

namespace {
std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '"':
        o += "\\\"";
        break;
      case '\\':
        o += "\\\\";
        break;
      case '\n':
        o += "\\n";
        break;
      case '\t':
        o += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char b[8];
          std::snprintf(b, sizeof b, "\\u%04x", c);
          o += b;
        } else {
          o += c;
        }
    }
  }
  return o;
}
std::string iso_time(std::uint64_t ns) {
  const std::time_t s = std::time_t(ns / 1000000000ull);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char b[64];
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%09" PRIu64 "Z", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                std::uint64_t(ns % 1000000000ull));
  return b;
}
std::string human_bytes(std::uint64_t n) {
  char b[32];
  if (n >= (1ull << 30))
    std::snprintf(b, sizeof b, "%.2f GiB", double(n) / double(1ull << 30));
  else if (n >= (1ull << 20))
    std::snprintf(b, sizeof b, "%.2f MiB", double(n) / double(1ull << 20));
  else if (n >= 1024)
    std::snprintf(b, sizeof b, "%.2f KiB", double(n) / 1024.0);
  else
    std::snprintf(b, sizeof b, "%" PRIu64 " B", n);
  return b;
}
}  // namespace

std::string info_to_json(const Info& in) {
  std::string o = "{";
  char b[512];
  o += "\"path\":\"" + json_escape(in.path) + "\"";
  std::snprintf(b, sizeof b,
                ",\"file_bytes\":%" PRIu64 ",\"start_ns\":%" PRIu64 ",\"end_ns\":%" PRIu64
                ",\"duration_s\":%.9f,\"message_count\":%" PRIu64 ",\"chunk_count\":%" PRIu64
                ",\"attachment_count\":%" PRIu64 ",\"metadata_count\":%" PRIu64,
                in.file_bytes, in.start_ns, in.end_ns, in.duration_s, in.message_count,
                in.chunk_count, in.attachment_count, in.metadata_count);
  o += b;
  o += ",\"profile\":\"" + json_escape(in.profile) + "\",\"library\":\"" + json_escape(in.library) +
       "\"";
  o += std::string(",\"has_summary\":") + (in.has_summary ? "true" : "false");
  o += ",\"damage\":\"" + json_escape(in.damage) + "\"";
  o += ",\"compression\":{";
  bool first = true;
  for (const auto& [name, c] : in.compression) {
    std::snprintf(b, sizeof b,
                  "%s\"%s\":{\"chunks\":%" PRIu64 ",\"compressed_bytes\":%" PRIu64
                  ",\"uncompressed_bytes\":%" PRIu64 "}",
                  first ? "" : ",", name.empty() ? "none" : json_escape(name).c_str(), c.chunks,
                  c.compressed_bytes, c.uncompressed_bytes);
    o += b;
    first = false;
  }
  o += "},\"channels\":[";
  first = true;
  for (const auto& c : in.channels) {
    if (!first) o += ",";
    first = false;
    std::snprintf(b, sizeof b,
                  "{\"id\":%u,\"count\":%" PRIu64 ",\"bytes\":%" PRIu64
                  ",\"frequency_hz\":%.6f,"
                  "\"first_log_time_ns\":%" PRIu64 ",\"last_log_time_ns\":%" PRIu64,
                  unsigned(c.id), c.message_count, c.message_bytes, c.frequency_hz,
                  c.first_log_time_ns, c.last_log_time_ns);
    o += b;
    o += ",\"topic\":\"" + json_escape(c.topic) + "\",\"type\":\"" + json_escape(c.schema_name) +
         "\",\"encoding\":\"" + json_escape(c.message_encoding) + "\",\"metadata\":{";
    bool f2 = true;
    for (const auto& [k, v] : c.metadata) {
      o += std::string(f2 ? "" : ",") + "\"" + json_escape(k) + "\":\"" + json_escape(v) + "\"";
      f2 = false;
    }
    o += "}}";
  }
  o += "]}";
  return o;
}

std::string info_to_text(const Info& in) {
  std::string o;
  char b[1024];
  std::snprintf(b, sizeof b, "path:        %s\nsize:        %s\nlibrary:     %s\n", in.path.c_str(),
                human_bytes(in.file_bytes).c_str(), in.library.c_str());
  o += b;
  if (in.message_count) {
    std::snprintf(b, sizeof b,
                  "start:       %s (%" PRIu64 " ns)\nend:         %s (%" PRIu64
                  " ns)\nduration:    %.3f s\n",
                  iso_time(in.start_ns).c_str(), in.start_ns, iso_time(in.end_ns).c_str(),
                  in.end_ns, in.duration_s);
    o += b;
  }
  std::snprintf(b, sizeof b, "messages:    %" PRIu64 "\nchunks:      %" PRIu64 "\n",
                in.message_count, in.chunk_count);
  o += b;
  for (const auto& [name, c] : in.compression) {
    std::snprintf(
        b, sizeof b, "  %-6s     %" PRIu64 " chunks, %s -> %s (ratio %.2f)\n",
        name.empty() ? "none" : name.c_str(), c.chunks, human_bytes(c.uncompressed_bytes).c_str(),
        human_bytes(c.compressed_bytes).c_str(),
        c.compressed_bytes ? double(c.uncompressed_bytes) / double(c.compressed_bytes) : 0.0);
    o += b;
  }
  std::snprintf(b, sizeof b,
                "attachments: %" PRIu64 "\nmetadata:    %" PRIu64 "\nsummary:     %s\n",
                in.attachment_count, in.metadata_count, in.has_summary ? "yes" : "no (not closed)");
  o += b;
  if (!in.damage.empty()) o += "damage:      " + in.damage + "\n";
  o += "channels:\n";
  for (const auto& c : in.channels) {
    std::snprintf(b, sizeof b, "  %-28s %-26s %8" PRIu64 " msgs  %9.3f Hz  %s\n", c.topic.c_str(),
                  c.schema_name.empty() ? "(no schema)" : c.schema_name.c_str(), c.message_count,
                  c.frequency_hz, human_bytes(c.message_bytes).c_str());
    o += b;
  }
  return o;
}

BagResult<RecoverReport> recover(const std::string& in_path, const std::string& out_path,
                                 std::optional<WriterOptions> options) {
  ReaderOptions ro;
  auto sr = StreamReader::open(in_path, ro);
  if (!sr) return unexpected(sr.error());
  RecoverReport rep;
  std::optional<McapWriter> w;
  auto ensure_writer = [&]() -> BagResult<void> {
    if (w) return {};
    WriterOptions wo = options.value_or(WriterOptions{});
    if (!options) {
      wo.compression = Compression::kZstd;
      if (const auto* c = sr->last_chunk()) {
        auto comp = parse_compression(c->compression);
        if (comp) wo.compression = *comp;
      }
    }
    auto nw = McapWriter::open(out_path, wo);
    if (!nw) return unexpected(nw.error());
    w.emplace(std::move(*nw));
    return {};
  };
  bool data_end = false;
  for (;;) {
    auto r = sr->next();
    if (!r) {
      if (rep.damage.empty()) rep.damage = r.error().message;
      if (sr->skip_damaged_record()) {
        rep.chunks_skipped++;
        continue;
      }
      break;
    }
    if (!*r) break;
    auto& rec = (*r)->record;
    if (std::holds_alternative<mcap::DataEnd>(rec)) data_end = true;
    if (data_end) continue;  // the summary is rebuilt, not copied
    BagResult<void> res;
    if (auto* s = std::get_if<mcap::Schema>(&rec)) {
      if (auto e = ensure_writer(); !e) return unexpected(e.error());
      res = w->add_schema(*s);
      if (res) rep.schemas++;
    } else if (auto* c = std::get_if<mcap::Channel>(&rec)) {
      if (auto e = ensure_writer(); !e) return unexpected(e.error());
      res = w->add_channel(*c);
      if (res) rep.channels++;
    } else if (auto* m = std::get_if<mcap::Message>(&rec)) {
      if (auto e = ensure_writer(); !e) return unexpected(e.error());
      res = w->write_message(*m);
      if (res) {
        rep.messages++;
      } else if (res.error().code == Error::kInvalidArgument) {
        rep.messages_dropped++;
        res = {};
      }
    } else if (auto* a = std::get_if<mcap::Attachment>(&rec)) {
      if (auto e = ensure_writer(); !e) return unexpected(e.error());
      res = w->write_attachment(*a);
      if (res) rep.attachments++;
    } else if (auto* md = std::get_if<mcap::Metadata>(&rec)) {
      if (auto e = ensure_writer(); !e) return unexpected(e.error());
      res = w->write_metadata(*md);
      if (res) rep.metadata++;
    }
    if (!res) {
      if (res.error().code == Error::kIo) return unexpected(res.error());
      // A record conflicting with an earlier one (damaged copy): keep the first.
    }
  }
  rep.bytes_read = sr->position();
  if (auto e = ensure_writer(); !e) return unexpected(e.error());
  auto c = w->close();
  if (!c) return unexpected(c.error());
  return rep;
}

}  // namespace argraph::bag
