// occlusion_renderer: virtual objects over camera images with real objects occluding them.
// Offline mode (files in, images out); see offline.h and libs/render.
#include <cstdio>

#include <CLI/CLI.hpp>

#include "offline.h"

int main(int argc, char** argv) {
  using argraph::occlusion_node::OfflineOptions;
  OfflineOptions o;
  CLI::App app{"occlusion_renderer: draws virtual objects over an image, hidden by real surfaces"};
  app.add_option("--image", o.image_path, "camera image (undistorted or rectified)")->required();
  app.add_option("--depth", o.depth_path, "depth map PFM, metres along z (inf/NaN unknown)");
  app.add_option("--disparity", o.disparity_path, "disparity PFM, pixels (inf/NaN unknown)");
  app.add_option("--middlebury-calib", o.middlebury_calib_path, "Middlebury calib.txt (f, baseline, doffs)");
  app.add_option("--baseline-m", o.baseline_m, "stereo baseline for --disparity without calib.txt");
  app.add_option("--doffs-px", o.doffs_px, "disparity offset for --disparity without calib.txt");
  app.add_option("--calibration", o.calibration_path, "camera file (argraph, ROS, OpenCV YAML) or calib.txt");
  app.add_option("--object", o.objects, "virtual object MODEL:x,y,z,qx,qy,qz,qw[:r,g,b] (camera frame, m)");
  app.add_option("--phantom", o.phantoms, "real object model MODEL:x,y,z,qx,qy,qz,qw (camera frame, m)");
  app.add_option("--mesh", o.mesh_path, "depth mesh OBJ/PLY in the camera frame (--mode mesh)");
  app.add_option("--mode", o.mode, "none|model|zbuffer|mesh|mixed")->capture_default_str();
  app.add_option("--near", o.near_m, "near clip, metres")->capture_default_str();
  app.add_option("--far", o.far_m, "far clip, metres")->capture_default_str();
  app.add_option("--out", o.out_path, "composite image")->required();
  app.add_option("--key-out", o.key_out_path, "key image (virtual objects on black)");
  app.add_option("--mask-out", o.mask_out_path, "mask image (255 = virtual)");
  CLI11_PARSE(app, argc, argv);
  auto ok = argraph::occlusion_node::run_offline(o);
  if (!ok) {
    std::fprintf(stderr, "occlusion_renderer: %s\n", ok.error().message.c_str());
    return ok.error().code == argraph::occlusion_node::OfflineError::kUsage ? 2 : 1;
  }
  return 0;
}
