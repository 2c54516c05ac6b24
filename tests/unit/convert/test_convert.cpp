#include <gtest/gtest.h>

#include <argraph/convert/convert.h>

namespace argraph::convert {
namespace {

template <class T>
const T* finish(flatbuffers::FlatBufferBuilder& b, flatbuffers::Offset<T> root) {
  b.Finish(root);
  flatbuffers::Verifier v(b.GetBufferPointer(), b.GetSize());
  EXPECT_TRUE(v.VerifyBuffer<T>(nullptr));
  return flatbuffers::GetRoot<T>(b.GetBufferPointer());
}

TEST(Convert, ImageRoundTripsPixelsStampAndFrame) {
  cv::Mat m(4, 5, CV_8UC3);
  cv::randu(m, 0, 255);
  flatbuffers::FlatBufferBuilder b;
  const auto* msg = finish(b, build_image(b, m, "bgr8", "camera_left", 1234567890123LL));
  EXPECT_EQ(from_time(msg->timestamp()), 1234567890123LL);
  EXPECT_EQ(msg->frame_id()->str(), "camera_left");
  EXPECT_EQ(msg->step(), 15u);
  auto view = image_view(*msg);
  ASSERT_TRUE(view) << view.error().message;
  EXPECT_EQ(cv::norm(*view, m, cv::NORM_INF), 0);
}

TEST(Convert, NonContinuousRoiIsPackedRowByRow) {
  cv::Mat big(10, 10, CV_32FC1);
  cv::randu(big, 0, 1);
  cv::Mat roi = big(cv::Rect(2, 3, 4, 5));
  flatbuffers::FlatBufferBuilder b;
  const auto* msg = finish(b, build_image(b, roi, "32FC1", "depth", 0));
  auto view = image_view(*msg);
  ASSERT_TRUE(view);
  EXPECT_EQ(cv::norm(*view, roi, cv::NORM_INF), 0);
}

TEST(Convert, ImageWithTooFewBytesIsRejected) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<std::uint8_t> data(10);
  const auto* msg = finish(b, foxglove::CreateRawImageDirect(b, nullptr, "c", 4, 4, "rgb8", 12, &data));
  auto view = image_view(*msg);
  ASSERT_FALSE(view);
  EXPECT_EQ(view.error().code, ConvertError::kBadSize);
}

TEST(Convert, UnknownEncodingIsNamed) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<std::uint8_t> data(16);
  const auto* msg = finish(b, foxglove::CreateRawImageDirect(b, nullptr, "c", 2, 2, "yuv420", 8, &data));
  auto view = image_view(*msg);
  ASSERT_FALSE(view);
  EXPECT_NE(view.error().message.find("yuv420"), std::string::npos);
}

TEST(Convert, CalibrationRoundTrips) {
  auto m = scene::CameraModel::pinhole(640, 480, 500, 501, 320, 240);
  m.frame_id = "camera_left";
  m.D = {0.1, -0.2, 0, 0, 0.05};
  flatbuffers::FlatBufferBuilder b;
  const auto* msg = finish(b, build_calibration(b, m, 5));
  auto back = camera_model(*msg);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->width_px, 640);
  EXPECT_DOUBLE_EQ(back->fy(), 501);
  EXPECT_EQ(back->D, m.D);
  EXPECT_EQ(back->frame_id, "camera_left");
}

TEST(Convert, TransformRoundTrips) {
  scene::Pose T = scene::Pose::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(1, 2, 3);
  flatbuffers::FlatBufferBuilder b;
  const auto* msg = finish(b, build_transform(b, T, "world", "camera", 7));
  EXPECT_EQ(msg->parent_frame_id()->str(), "world");
  auto back = pose(*msg);
  ASSERT_TRUE(back);
  EXPECT_TRUE(back->isApprox(T, 1e-12));
}

}  // namespace
}  // namespace argraph::convert
