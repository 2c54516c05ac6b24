// image_writer: writes every foxglove.RawImage of the given topics to files: 8-bit images as
// PNG (rgb8/bgr8/mono8/rgba8), 32FC1 (depth, disparity) as PFM. Files are named after the
// topic and the message's index on that topic: out_dir/render_composite_0003.png.
#include <algorithm>
#include <filesystem>

#include <argraph/convert/convert.h>
#include <argraph/node/start.h>
#include <argraph/scene/pfm.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

using namespace argraph;

int main(int argc, char** argv) {
  node::Params params;
  params.declare_string_list("topics", {"/render/composite"}, "image topics to write");
  params.declare_string("out_dir", "out", "folder for the files (created if missing)");
  params.declare_int("max_frames", 0, "stop after this many images in all (0: never)", {0, 1e9});
  auto started = node::start_node(argc, argv, "image_writer", std::move(params),
                                  "Writes image topics to PNG / PFM files");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  const std::filesystem::path dir = n.params().get_string("out_dir");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    n.log().error("cannot create '{}': {}", dir.string(), ec.message());
    return 1;
  }
  const std::int64_t max_frames = n.params().get_int("max_frames");
  std::int64_t written = 0;
  std::vector<node::Subscription> subs;
  for (const std::string& topic : n.params().get_string_list("topics")) {
    auto resolved = n.resolve(topic);
    if (!resolved) return n.log().error("{}", resolved.error().message), 2;
    std::string stem = resolved->substr(1);
    std::replace(stem.begin(), stem.end(), '/', '_');
    auto index = std::make_shared<int>(0);
    auto sub = n.subscribe<foxglove::RawImage>(
        topic, [&, stem, index](const foxglove::RawImage& msg, const bus::Sample&) {
          auto view = convert::image_view(msg);
          if (!view) return n.report_error(stem + ": " + view.error().message);
          char name[64];
          const bool is_float = view->depth() == CV_32F;
          std::snprintf(name, sizeof name, "_%04d.%s", (*index)++, is_float ? "pfm" : "png");
          const std::string path = (dir / (stem + name)).string();
          bool ok = true;
          if (is_float) {
            ok = bool(scene::write_pfm(path, *view));
          } else {
            cv::Mat out = *view;
            const std::string enc = msg.encoding()->str();
            if (enc == "rgb8") cv::cvtColor(*view, out, cv::COLOR_RGB2BGR);
            if (enc == "rgba8") cv::cvtColor(*view, out, cv::COLOR_RGBA2BGRA);
            ok = cv::imwrite(path, out);
          }
          if (!ok) return n.report_error("cannot write " + path);
          if (max_frames && ++written >= max_frames) n.request_shutdown();
        });
    if (!sub) return n.log().error("{}", sub.error().message), 1;
    subs.push_back(std::move(*sub));
  }
  return n.spin() ? 0 : 1;
}
