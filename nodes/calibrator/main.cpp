// calibrator: camera, stereo, landmark-registration and pointer calibration on files.
//   calibrator intrinsics --images GLOB --board chessboard:9x6:SQUARE_M --out FILE.yaml [--json]
//   calibrator stereo --left GLOB --right GLOB --board ... --out FILE.yaml [--json]
//   calibrator register --calibration FILE --model-points FILE --image-points FILE [--json]
//   calibrator pivot --poses FILE [--json]
//   calibrator pointer-register --model-points FILE --touched-points FILE [--json]
//   calibrator node [--param board=...] [--param trigger=TOPIC] ...   (bus node; bus_mode.h)
// Exit codes: 0 ok, 1 calibration failed or missed its quality threshold (nothing written),
// 2 bad input. The algorithms live in libs/calib; this file only parses arguments.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstring>

#include "bus_mode.h"
#include "commands.h"

using namespace argraph::calibrator;

int main(int argc, char** argv) {
  if (argc > 1 && std::strcmp(argv[1], "node") == 0) {
#ifdef ARGRAPH_CALIBRATOR_NODE
    return run_node(argc, argv);
#else
    std::fprintf(stderr, "calibrator: built without the node runtime; `calibrator node` is unavailable\n");
    return 2;
#endif
  }
  CLI::App app{"argraph calibrator: intrinsics, stereo, registration, pointer calibration"};
  app.require_subcommand(1);

  IntrinsicsArgs ia;
  auto* intr = app.add_subcommand("intrinsics", "camera intrinsics from board images");
  intr->add_option("--images", ia.images, "image glob, e.g. 'data/left*.jpg'")->required();
  intr->add_option("--board", ia.board, "chessboard:COLSxROWS:SQUARE_M or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]")
      ->required();
  intr->add_option("--out", ia.out, "calibration file to write (argraph.camera/1 YAML)")->required();
  intr->add_option("--format", ia.format, "file format: argraph, ros (camera_info YAML) or opencv (FileStorage)")
      ->capture_default_str();
  intr->add_option("--min-views", ia.min_views, "fewest usable views")->capture_default_str();
  intr->add_option("--max-rms-px", ia.max_rms_px, "quality threshold")->capture_default_str();
  intr->add_flag("--rational", ia.rational, "fit the rational distortion model (k4 k5 k6)");
  intr->add_flag("--json", ia.json, "print one JSON object");

  StereoArgs sa;
  auto* st = app.add_subcommand("stereo", "stereo pair calibration and rectification");
  st->add_option("--left", sa.left, "left image glob")->required();
  st->add_option("--right", sa.right, "right image glob (same order)")->required();
  st->add_option("--board", sa.board, "board, as for intrinsics")->required();
  st->add_option("--out", sa.out, "stereo file to write (argraph.stereo/1 YAML)")->required();
  st->add_option("--max-rms-px", sa.max_rms_px, "quality threshold on the stereo RMS")->capture_default_str();
  st->add_option("--max-vertical-disparity-px", sa.max_vertical_disparity_px,
                 "quality threshold on the rectified corners' mean vertical disparity")
      ->capture_default_str();
  st->add_flag("--json", sa.json, "print one JSON object");

  RegisterArgs ra;
  auto* reg = app.add_subcommand("register", "T_camera_object from model landmarks and their pixels");
  reg->add_option("--calibration", ra.calibration, "camera file (ours, ROS camera_info or OpenCV)")->required();
  reg->add_option("--model-points", ra.model_points, "text file: x y z per line (object frame, metres)")->required();
  reg->add_option("--image-points", ra.image_points, "text file: u v per line (pixels), same order")->required();
  reg->add_option("--solver", ra.solver, "p3p (Kneip) or epnp, inside RANSAC")->capture_default_str();
  reg->add_option("--threshold-px", ra.threshold_px, "RANSAC inlier threshold")->capture_default_str();
  reg->add_flag("--json", ra.json, "print one JSON object");

  PivotArgs pa;
  auto* piv = app.add_subcommand("pivot", "pointer tip offset from poses rotating about the tip");
  piv->add_option("--poses", pa.poses, "text file: T_world_pointer as x,y,z,qx,qy,qz,qw per line")->required();
  piv->add_option("--max-rms-m", pa.max_rms_m, "quality threshold")->capture_default_str();
  piv->add_flag("--json", pa.json, "print one JSON object");

  PointerRegisterArgs pr;
  auto* preg = app.add_subcommand("pointer-register", "T_world_object from landmarks touched with the pointer");
  preg->add_option("--model-points", pr.model_points, "landmarks in the object frame: x y z per line")->required();
  preg->add_option("--touched-points", pr.touched_points, "the same landmarks touched, world frame")->required();
  preg->add_option("--method", pr.method, "arun or umeyama")->capture_default_str();
  preg->add_flag("--json", pr.json, "print one JSON object");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (*intr) return run_intrinsics(ia);
  if (*st) return run_stereo(sa);
  if (*reg) return run_register(ra);
  if (*piv) return run_pivot(pa);
  return run_pointer_register(pr);
}
