// bag_recorder: `argraph bag record` as a node for launch files. Records until SIGINT/SIGTERM
// (the launcher stops it last-started-first), then writes the summary. The output's folder
// is created when missing (exit 1 naming it when that fails).
#include <filesystem>
#include <system_error>
#include <thread>

#include <argraph/bag/recorder.h>
#include <argraph/node/start.h>
#include <spdlog/spdlog.h>

using namespace argraph;

int main(int argc, char** argv) {
  node::Params params;
  params.declare_string("output", "session.mcap", "MCAP file to write");
  params.declare_string_list("topics", {}, "topics to record (empty: all, new ones included)");
  params.declare_string("compression", "lz4", "chunk compression", {"zstd", "lz4", "none"});
  params.declare_int("chunk_size", 4 << 20, "chunk size in bytes", {1024, 1 << 30});
  params.declare_double("lz4_min_saving", 0.125,
                        "lz4 early abort: a slice lz4 shrinks by less than this fraction stores "
                        "the next 2 MiB raw (0: compress everything)",
                        {0.0, 0.99});
  params.declare_bool("lockstep", false, "ack each message for lockstep replay");
  params.declare_bool("direct_io", true,
                      "write chunks with O_DIRECT where the file system allows it");
  params.declare_bool("lend_samples", true,
                      "compress messages of 64 KiB and more in their bus slots instead of copying "
                      "them (at most half a topic's slots held)");
  params.declare_int("writer_threads", 0,
                     "threads compressing chunks in parallel (0: one per CPU, at most 4)", {0, 64});
  auto started = node::start_node(argc, argv, "bag_recorder", std::move(params),
                                  "Records bus topics into an MCAP file");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  const node::Params& p = n.params();
  bag::RecorderOptions o;
  o.output_path = p.get_string("output");
  if (o.output_path.empty()) return n.log().error("parameter output: expected a file path"), 2;
  const std::filesystem::path folder = std::filesystem::path(o.output_path).parent_path();
  if (!folder.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(folder, ec);
    if (ec || !std::filesystem::is_directory(folder)) {
      return n.log().error("cannot create the folder '{}' of output '{}': {}", folder.string(),
                           o.output_path, ec ? ec.message() : "not a directory"),
             1;
    }
  }
  o.topics = p.get_string_list("topics");
  o.all = o.topics.empty();
  auto compression = bag::parse_compression(p.get_string("compression"));
  if (!compression) return n.log().error("{}", compression.error().message), 2;
  o.writer.compression = *compression;
  o.writer.chunk_size_bytes = std::uint64_t(p.get_int("chunk_size"));
  o.writer.lz4_min_saving = p.get_double("lz4_min_saving");
  o.writer.writer_threads = int(p.get_int("writer_threads"));
  o.writer.direct_io = p.get_bool("direct_io");
  o.lend_samples = p.get_bool("lend_samples");
  o.lockstep = p.get_bool("lockstep") || n.lockstep();
  o.node_name = n.fully_qualified_name();
  o.graph = n.graph();
  auto recorder = bag::Recorder::create(o);
  if (!recorder) return n.log().error("{}", recorder.error().message), 1;
  std::atomic<bool> stop{false};
  bag::BagResult<bag::RecorderStats> stats = bag::RecorderStats{};
  std::thread t([&] { stats = recorder->run(&stop); });
  while (n.ok()) (void)n.spin_once(std::chrono::milliseconds(100));
  stop = true;
  t.join();
  if (!stats) return n.log().error("{}", stats.error().message), 1;
  n.log().info(
      "recorded {} messages ({} bytes, {} dropped, {} lent from their slots) into {} "
      "(chunks {}){}",
      stats->messages, stats->bytes, stats->dropped, stats->lent, o.output_path,
      stats->writer.direct_io ? "with O_DIRECT" : "through the page cache",
      stats->writer.lz4_skipped_bytes == 0
          ? std::string()
          : "; " + std::to_string(stats->writer.lz4_skipped_bytes) + " of " +
                std::to_string(stats->writer.uncompressed_chunk_bytes) +
                " chunk bytes stored raw (lz4 shrank them by less than lz4_min_saving)");
  return stats->dropped ? 1 : 0;
}
