// The MCAP conformance record streams ($ARGRAPH_DATA_DIR/mcap-conformance): for each variant,
// write its records with McapWriter using the variant's features; then our streaming reader
// and the reference Python reader must both report exactly the variant's records (offsets,
// lengths and CRCs included, so the files are the suite's files byte for byte).
#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::Json;
using bagtest::TempDir;
namespace fs = std::filesystem;

namespace {

std::string conformance_dir() {
  const char* d = std::getenv("ARGRAPH_DATA_DIR");
  if (!d) return "";
  const auto p = fs::path(d) / "mcap-conformance";
  return fs::exists(p) ? p.string() : "";
}

std::vector<std::string> variant_files() {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(conformance_dir())) {
    if (e.path().extension() == ".json") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::uint64_t num(const Json& j) { return std::stoull(j.str); }
mcap::Bytes bytes(const Json& j) {
  mcap::Bytes b;
  for (const auto& x : j.arr) b.push_back(std::uint8_t(num(x)));
  return b;
}
mcap::KeyValues kv(const Json& j) {
  mcap::KeyValues out;
  for (const auto& [k, v] : j.obj) out.emplace_back(k, v.str);
  return out;
}
const Json& field(const Json& rec, const std::string& name) {
  for (const auto& f : rec.get("fields")->arr) {
    if (f.arr[0].str == name) return f.arr[1];
  }
  static Json none;
  ADD_FAILURE() << "no field " << name;
  return none;
}

// Writes the data records of a variant with its features; returns "" or an error.
std::string write_variant(const Json& spec, const std::string& out) {
  std::set<std::string> features;
  for (const auto& f : spec.get("meta")->get("variant")->get("features")->arr) features.insert(f.str);
  WriterOptions o;
  o.compression = Compression::kNone;
  o.chunk_size_bytes = 1ull << 32;
  o.library = "";
  o.use_chunks = features.count("ch");
  o.message_indexes = features.count("mx");
  o.chunk_indexes = features.count("chx");
  o.statistics = features.count("st");
  o.repeat_schemas = features.count("rsh");
  o.repeat_channels = features.count("rch");
  o.attachment_indexes = features.count("ax");
  o.metadata_indexes = features.count("mdx");
  o.summary_offsets = features.count("sum");
  o.pad_records = features.count("pad");
  auto w = McapWriter::open(out, o);
  if (!w) return w.error().message;
  for (const Json& rec : spec.get("records")->arr) {
    const std::string& type = rec.get("type")->str;
    BagResult<void> r;
    if (type == "DataEnd") break;
    if (type == "Schema") {
      r = w->add_schema(mcap::Schema{std::uint16_t(num(field(rec, "id"))), field(rec, "name").str,
                                     field(rec, "encoding").str, bytes(field(rec, "data"))});
    } else if (type == "Channel") {
      r = w->add_channel(mcap::Channel{std::uint16_t(num(field(rec, "id"))),
                                       std::uint16_t(num(field(rec, "schema_id"))),
                                       field(rec, "topic").str, field(rec, "message_encoding").str,
                                       kv(field(rec, "metadata"))});
    } else if (type == "Message") {
      r = w->write_message(std::uint16_t(num(field(rec, "channel_id"))),
                           std::uint32_t(num(field(rec, "sequence"))), num(field(rec, "log_time")),
                           num(field(rec, "publish_time")), bytes(field(rec, "data")));
    } else if (type == "Attachment") {
      mcap::Attachment a;
      a.log_time_ns = num(field(rec, "log_time"));
      a.create_time_ns = num(field(rec, "create_time"));
      a.name = field(rec, "name").str;
      a.media_type = field(rec, "media_type").str;
      a.data = bytes(field(rec, "data"));
      r = w->write_attachment(a);
    } else if (type == "Metadata") {
      r = w->write_metadata(mcap::Metadata{field(rec, "name").str, kv(field(rec, "metadata"))});
    }
    if (!r) return r.error().message;
  }
  auto c = w->close();
  return c ? "" : c.error().message;
}

}  // namespace

TEST(McapConformance, OurReaderReportsExactlyEachVariantsRecords) {
  if (conformance_dir().empty()) GTEST_SKIP() << "ARGRAPH_DATA_DIR/mcap-conformance not set";
  TempDir dir;
  const auto files = variant_files();
  ASSERT_GT(files.size(), 100u);
  int checked = 0;
  for (const auto& path : files) {
    SCOPED_TRACE(path);
    Json spec;
    ASSERT_TRUE(bagtest::parse_json_file(path, &spec));
    const std::string out = dir.file(fs::path(path).stem().string() + ".mcap");
    ASSERT_EQ(write_variant(spec, out), "");
    std::vector<std::string> want;
    for (const Json& r : spec.get("records")->arr) want.push_back(bagtest::canonical(r));
    auto reader = StreamReader::open(out);
    ASSERT_TRUE(reader);
    std::string err;
    const auto got = bagtest::canonical_stream(*reader, &err);
    EXPECT_EQ(err, "");
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], want[i]) << "record " << i;
    ++checked;
  }
  EXPECT_EQ(checked, int(files.size()));
}

TEST(McapConformance, ReferencePythonReaderReportsExactlyEachVariantsRecords) {
  if (conformance_dir().empty()) GTEST_SKIP() << "ARGRAPH_DATA_DIR/mcap-conformance not set";
  const std::string py = bagtest::venv_python();
  ASSERT_NE(py, "") << "no venv python: run scripts/install-deps.sh BUILD_DIR";
  TempDir dir;
  std::string args;
  int n = 0;
  for (const auto& path : variant_files()) {
    Json spec;
    ASSERT_TRUE(bagtest::parse_json_file(path, &spec));
    const std::string out = dir.file(fs::path(path).stem().string() + ".mcap");
    ASSERT_EQ(write_variant(spec, out), "");
    args += " '" + out + "=" + path + "'";
    ++n;
  }
  const auto [rc, text] = bagtest::run(py + " " + ARGRAPH_SOURCE_DIR +
                                       "/tests/unit/bag/mcap_check.py conformance" + args);
  EXPECT_EQ(rc, 0) << text.substr(0, 4000);
  int ok = 0;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) ok += line.rfind("OK ", 0) == 0;
  EXPECT_EQ(ok, n) << text.substr(0, 4000);
}
