// render_figure_model_based: the paper's model-based occlusion figure on real data. A
// chessboard (opencv-doc left06.jpg) is registered with solvePnP and drawn as a phantom; virtual
// cubes behind it, through it and in front of it are rendered with mode none (virtual over
// real) and mode model (the board hides what is behind it).
//
// Usage: render_figure_model_based IMAGE INTRINSICS.yml OUT_DIR
//   writes OUT_DIR/fig5_model_none.png, fig5_model_based.png, fig5_model_key.png and prints
//   the registered pose T_camera_board as a JSON line.
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/render/occlusion_renderer.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

using namespace argraph;

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s IMAGE INTRINSICS.yml OUT_DIR\n", argv[0]);
    return 2;
  }
  const std::string out_dir = argv[3];
  auto cam = scene::read_camera_model(argv[2]);
  if (!cam) {
    std::fprintf(stderr, "%s\n", cam.error().message.c_str());
    return 1;
  }
  const cv::Mat raw = cv::imread(argv[1], cv::IMREAD_COLOR);
  if (raw.empty() || raw.cols != cam->width_px || raw.rows != cam->height_px) {
    std::fprintf(stderr, "cannot read %s at the calibration's size\n", argv[1]);
    return 1;
  }
  // Undistort: the renderer draws an ideal pinhole with the same K.
  const cv::Mat K(3, 3, CV_64F, cam->K.data());
  const cv::Mat D(1, int(cam->D.size()), CV_64F, cam->D.data());
  cv::Mat image;
  cv::undistort(raw, image, K, D);
  scene::CameraModel pinhole = scene::CameraModel::pinhole(cam->width_px, cam->height_px, cam->fx(),
                                                           cam->fy(), cam->cx(), cam->cy());
  // Register the board: 9x6 inner corners, 25 mm squares (left_intrinsics.yml).
  const cv::Size pattern(9, 6);
  const double square_m = 0.025;
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(gray, pattern, corners)) {
    std::fprintf(stderr, "no 9x6 chessboard in %s\n", argv[1]);
    return 1;
  }
  cv::cornerSubPix(gray, corners, {11, 11}, {-1, -1},
                   {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01});
  std::vector<cv::Point3f> board;
  for (int j = 0; j < pattern.height; ++j)
    for (int i = 0; i < pattern.width; ++i) board.emplace_back(float(i * square_m), float(j * square_m), 0.f);
  cv::Vec3d rvec, tvec;
  cv::solvePnP(board, corners, K, cv::noArray(), rvec, tvec);
  std::vector<cv::Point2f> reproj;
  cv::projectPoints(board, rvec, tvec, K, cv::noArray(), reproj);
  double rms = 0;
  for (size_t i = 0; i < reproj.size(); ++i) rms += std::pow(cv::norm(reproj[i] - corners[i]), 2);
  rms = std::sqrt(rms / double(reproj.size()));
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  scene::Pose T_camera_board = scene::Pose::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T_camera_board.linear()(r, c) = R(r, c);
    T_camera_board.translation()[r] = tvec[r];
  }
  std::printf("{\"figure\":\"model_based\",\"T_camera_board\":\"%s\",\"reprojection_rms_px\":%.3f}\n",
              scene::format_pose(T_camera_board).c_str(), rms);

  render::RendererOptions options;
  options.mode = render::OcclusionMode::kModel;
  auto r = render::OcclusionRenderer::create(pinhole, options);
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().message.c_str());
    return 1;
  }
  std::fprintf(stderr, "%s\n", r->context_info().summary().c_str());
  // The physical board: 10x7 squares plus a half-square white margin, 5 mm thick, behind
  // its front plane (board z points away from the camera).
  const double bw = 11 * square_m, bh = 8 * square_m, thick = 0.005;
  const auto board_id = *r->add_model(render::make_box(bw, bh, thick));
  const auto cube = *r->add_model(render::make_box(0.06, 0.06, 0.06));
  auto in_board = [&](double x, double y, double z, double rz) {
    scene::Pose T = scene::Pose::Identity();
    T.linear() = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(x, y, z);
    return T_camera_board * T;
  };
  const double cx_b = 4 * square_m, cy_b = 2.5 * square_m;  // board centre in board frame
  const std::vector<render::PhantomObject> phantoms{
      {board_id, T_camera_board * scene::Pose(Eigen::Translation3d(cx_b, cy_b, thick / 2)),
       render::ParentFrame::kCamera}};
  const std::vector<render::VirtualObject> objects{
      // Behind the board, sticking out past its right edge.
      {cube, in_board(cx_b + bw / 2 + 0.01, cy_b - 0.02, 0.05, 0.3), render::ParentFrame::kCamera, {},
       std::array<float, 4>{0.95f, 0.25f, 0.15f, 1}},
      // Through the board: the half behind the plane is hidden.
      {cube, in_board(cx_b - 0.03, cy_b + 0.02, 0.0, 0.8), render::ParentFrame::kCamera, {},
       std::array<float, 4>{0.2f, 0.8f, 0.25f, 1}},
      // In front of the board.
      {cube, in_board(cx_b + 0.06, cy_b - 0.04, -0.05, -0.4), render::ParentFrame::kCamera,
       {}, std::array<float, 4>{0.25f, 0.45f, 0.95f, 1}},
      // Behind the board, peeking out at the bottom edge.
      {cube, in_board(cx_b + 0.02, cy_b + bh / 2 + 0.015, 0.05, 1.2), render::ParentFrame::kCamera, {},
       std::array<float, 4>{0.95f, 0.85f, 0.2f, 1}}};
  render::FrameInput in;
  in.image = image;
  in.objects = objects;
  in.phantoms = phantoms;
  render::FrameOutputs model_out, none_out;
  r->set_mode(render::OcclusionMode::kNone);
  if (!r->render(in, {true, false, false}, &none_out)) return 1;
  r->set_mode(render::OcclusionMode::kModel);
  if (!r->render(in, {true, true, false}, &model_out)) return 1;
  const bool ok = cv::imwrite(out_dir + "/fig5_model_none.png", none_out.composite) &&
                  cv::imwrite(out_dir + "/fig5_model_based.png", model_out.composite) &&
                  cv::imwrite(out_dir + "/fig5_model_key.png", model_out.key);
  if (!ok) {
    std::fprintf(stderr, "cannot write into %s\n", out_dir.c_str());
    return 1;
  }
  return 0;
}
