#include "datasets.h"

#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace argraph::bench {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

std::uint32_t le32(const unsigned char* p) {
  return p[0] | (p[1] << 8) | (p[2] << 16) | (std::uint32_t(p[3]) << 24);
}
std::uint16_t le16(const unsigned char* p) { return std::uint16_t(p[0] | (p[1] << 8)); }

// Parses a .npy buffer ('<f4' or '<f8', 2-D, C order).
cv::Mat parse_npy(const std::string& npy) {
  if (npy.size() < 10 || npy.compare(0, 6, "\x93NUMPY") != 0) return {};
  const auto* u = reinterpret_cast<const unsigned char*>(npy.data());
  const int major = u[6];
  std::size_t hlen = major == 1 ? le16(u + 8) : le32(u + 8);
  std::size_t hstart = major == 1 ? 10 : 12;
  const std::string header = npy.substr(hstart, hlen);
  const bool f8 = header.find("'<f8'") != std::string::npos;
  if (!f8 && header.find("'<f4'") == std::string::npos) return {};
  if (header.find("'fortran_order': False") == std::string::npos) return {};
  const auto sp = header.find("'shape': (");
  if (sp == std::string::npos) return {};
  int rows = 0, cols = 0;
  if (std::sscanf(header.c_str() + sp + 10, "%d, %d", &rows, &cols) != 2) return {};
  const std::size_t need = std::size_t(rows) * cols * (f8 ? 8 : 4);
  if (npy.size() < hstart + hlen + need) return {};
  const char* data = npy.data() + hstart + hlen;
  cv::Mat out(rows, cols, CV_32FC1);
  if (f8) {
    cv::Mat(rows, cols, CV_64FC1, const_cast<char*>(data)).convertTo(out, CV_32F);
  } else {
    std::memcpy(out.data, data, need);
  }
  return out;
}

cv::Mat gt_from_pgm(const std::string& path, double scale) {
  cv::Mat g = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (g.empty()) return {};
  cv::Mat f;
  g.convertTo(f, CV_32F, 1.0 / scale);
  f.setTo(kNaN, g == 0);
  return f;
}

bool add(std::vector<StereoDataset>* out, StereoDataset d, const std::string& mask_path) {
  if (d.left.empty() || d.right.empty() || d.gt_px.empty()) {
    std::fprintf(stderr, "bench_stereo: dataset %s missing, skipped\n", d.name.c_str());
    return false;
  }
  cv::Mat known = d.gt_px == d.gt_px;  // not NaN
  if (!mask_path.empty()) {
    cv::Mat m = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
    if (m.empty()) {
      std::fprintf(stderr, "bench_stereo: mask %s missing, skipped\n", mask_path.c_str());
      return false;
    }
    known &= (m == 255);
  }
  d.eval_mask = known;
  out->push_back(std::move(d));
  return true;
}

}  // namespace

cv::Mat read_npz_first_array(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return {};
  std::string zip((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const auto* u = reinterpret_cast<const unsigned char*>(zip.data());
  if (zip.size() < 30 || le32(u) != 0x04034b50) return {};  // local file header
  const int method = le16(u + 8);
  std::uint32_t csize = le32(u + 18), usize = le32(u + 22);
  const std::size_t off = 30 + le16(u + 26) + le16(u + 28);
  if ((le16(u + 6) & 8) != 0 || csize == 0xffffffffu) return {};  // streamed / zip64: unsupported
  if (off + csize > zip.size()) return {};
  std::string npy(usize, '\0');
  if (method == 0) {
    npy.assign(zip, off, csize);
  } else if (method == 8) {
    z_stream zs{};
    if (inflateInit2(&zs, -15) != Z_OK) return {};
    zs.next_in = reinterpret_cast<Bytef*>(&zip[off]);
    zs.avail_in = csize;
    zs.next_out = reinterpret_cast<Bytef*>(npy.data());
    zs.avail_out = usize;
    const int rc = inflate(&zs, Z_FINISH);
    inflateEnd(&zs);
    if (rc != Z_STREAM_END) return {};
  } else {
    return {};
  }
  return parse_npy(npy);
}

std::vector<StereoDataset> load_datasets() {
  std::vector<StereoDataset> out;
  const std::string cv_data = "/usr/share/doc/opencv-doc/examples/data/";
  {
    StereoDataset d;
    d.name = "aloe";
    d.left = cv::imread(cv_data + "aloeL.jpg", cv::IMREAD_COLOR);
    d.right = cv::imread(cv_data + "aloeR.jpg", cv::IMREAD_COLOR);
    // Measured: aloeGT.png is at the scale of aloeL.jpg (1282x1110; median SGBM / GT ratio
    // 1.002, quartiles 1.000 / 1.007), value = disparity in pixels, 0 = unknown (3.4 %).
    d.gt_px = gt_from_pgm(cv_data + "aloeGT.png", 1.0);
    d.num_disparities = 224;  // GT max 211
    d.focal_px = 3740;        // nominal (Middlebury 2006 full size)
    d.baseline_m = 0.16;
    StereoDataset half;
    if (add(&out, d, "")) {
      // 640x480 crop of the half-size pair, 128 disparities: the frame-rate case.
      half.name = "aloe-640x480";
      const cv::Rect roi(0, 35, 640, 480);
      cv::Mat l, r, g;
      cv::resize(d.left, l, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
      cv::resize(d.right, r, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
      cv::Mat gt8 = cv::imread(cv_data + "aloeGT.png", cv::IMREAD_UNCHANGED), gts;
      cv::resize(gt8, gts, cv::Size(), 0.5, 0.5, cv::INTER_NEAREST);
      half.left = l(roi).clone();
      half.right = r(roi).clone();
      gts(roi).convertTo(g, CV_32F, 0.5);
      g.setTo(kNaN, gts(roi) == 0);
      half.gt_px = g;
      half.num_disparities = 128;
      half.focal_px = 1870;
      half.baseline_m = 0.16;
      add(&out, half, "");
    }
  }
  {
    const std::string sk = "/usr/lib/python3/dist-packages/skimage/data/";
    StereoDataset d;
    d.name = "motorcycle";
    d.left = cv::imread(sk + "motorcycle_left.png", cv::IMREAD_COLOR);
    d.right = cv::imread(sk + "motorcycle_right.png", cv::IMREAD_COLOR);
    // Checked: the npz holds a 500x741 float32 array, the size of the png pair (so not
    // downscaled against it), inf = unknown (27226 px), finite values 7.2 .. 59.9 px.
    d.gt_px = read_npz_first_array(sk + "motorcycle_disp.npz");
    if (!d.gt_px.empty()) d.gt_px.setTo(kNaN, d.gt_px == std::numeric_limits<float>::infinity());
    d.num_disparities = 64;  // GT 7.2 .. 59.9
    // Middlebury 2014 Motorcycle calib.txt scaled to the 1/4 size of the skimage copy.
    d.focal_px = 3979.911 / 4;
    d.baseline_m = 0.193001;
    d.doffs_px = 124.343 / 4;
    d.cx_px = 1244.772 / 4;
    d.cy_px = 1019.507 / 4;
    if (!d.gt_px.empty() && d.gt_px.size() != d.left.size()) {
      std::fprintf(stderr, "bench_stereo: motorcycle GT %dx%d differs from the pair, skipped\n",
                   d.gt_px.cols, d.gt_px.rows);
    } else {
      add(&out, d, "");
    }
  }
  const char* env = std::getenv("ARGRAPH_DATA_DIR");
  if (env == nullptr || *env == '\0') {
    std::fprintf(stderr, "bench_stereo: ARGRAPH_DATA_DIR unset, Middlebury 2001/2003 skipped\n");
    return out;
  }
  const std::string root = env;
  {
    const std::string p = root + "/middlebury-2001-tsukuba/";
    StereoDataset d;
    d.name = "tsukuba";
    d.left = cv::imread(p + "scene1.row3.col3.ppm", cv::IMREAD_COLOR);
    d.right = cv::imread(p + "scene1.row3.col4.ppm", cv::IMREAD_COLOR);
    d.gt_px = gt_from_pgm(p + "truedisp.row3.col3.pgm", 16.0);
    d.num_disparities = 16;
    d.focal_px = 615;
    d.baseline_m = 0.1;
    d.disc_mask = cv::imread(p + "disc.png", cv::IMREAD_GRAYSCALE) == 255;
    add(&out, d, p + "nonocc.png");
  }
  for (const char* scene : {"cones", "teddy"}) {
    const std::string p = root + "/middlebury-2003/" + scene + "/";
    StereoDataset d;
    d.name = scene;
    d.left = cv::imread(p + "im2.png", cv::IMREAD_COLOR);
    d.right = cv::imread(p + "im6.png", cv::IMREAD_COLOR);
    d.gt_px = gt_from_pgm(p + "disp2.pgm", 4.0);
    d.num_disparities = 64;
    d.focal_px = 1000;
    d.baseline_m = 0.16;
    d.disc_mask = cv::imread(p + "disc.png", cv::IMREAD_GRAYSCALE) == 255;
    add(&out, d, p + "nonocc.png");
  }
  return out;
}

// --set key=value overrides of MatcherOptions, for tuning (census_* keys reach the census
// matcher only; the shared uniq / lr / speckle keys both).
bool apply_matcher_setting(stereo::MatcherOptions* o, const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos) return false;
  const std::string k = kv.substr(0, eq);
  const double v = std::atof(kv.c_str() + eq + 1);
  if (k == "simd") return stereo::parse_simd_level(kv.substr(eq + 1), &o->simd);
  if (k == "census_w")
    o->census_width_px = int(v);
  else if (k == "census_h")
    o->census_height_px = int(v);
  else if (k == "census_p1")
    o->census_p1 = int(v);
  else if (k == "census_p2")
    o->census_p2 = int(v);
  else if (k == "census_paths")
    o->census_paths = int(v);
  else if (k == "census_threads")
    o->census_threads = int(v);
  else if (k == "block")
    o->block_size_px = int(v);
  else if (k == "p1")
    o->p1_factor = int(v);
  else if (k == "p2")
    o->p2_factor = int(v);
  else if (k == "uniq")
    o->uniqueness_ratio = int(v);
  else if (k == "lr")
    o->lr_max_diff_px = int(v);
  else if (k == "speckle")
    o->speckle_window_px = int(v);
  else if (k == "speckle_range")
    o->speckle_range_px = int(v);
  else if (k == "cap")
    o->prefilter_cap = int(v);
  else if (k == "mode")
    o->mode = v == 5   ? stereo::SgbmMode::k5Path
              : v == 8 ? stereo::SgbmMode::k8Path
                       : stereo::SgbmMode::k3Way;
  else if (k == "color")
    o->use_color = v != 0;
  else if (k == "lambda")
    o->fgs_lambda = v;
  else if (k == "sigma")
    o->fgs_sigma_color = v;
  else if (k == "disc_r")
    o->discontinuity_radius_px = int(v);
  else if (k == "disc_step")
    o->discontinuity_step_px = v;
  else if (k == "disc_conf")
    o->discontinuity_confidence = v;
  else if (k == "fill_conf")
    o->fill_confidence = v;
  else if (k == "keep")
    o->keep_matched = v != 0;
  else if (k == "color_guide")
    o->color_guide = v != 0;
  else if (k == "fgs_iter")
    o->fgs_iterations = int(v);
  else if (k == "min_conf")
    o->min_confidence = v;
  else
    return false;
  return true;
}

}  // namespace argraph::bench
