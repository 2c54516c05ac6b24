#include <argraph/calib/board.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "test_data.h"

namespace argraph::calib {
namespace {

TEST(Board, ParsesAChessboard) {
  auto b = parse_board("chessboard:9x6:0.025");
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_EQ(b->kind, BoardKind::kChessboard);
  EXPECT_EQ(b->cols, 9);
  EXPECT_EQ(b->rows, 6);
  EXPECT_DOUBLE_EQ(b->square_m, 0.025);
  EXPECT_EQ(b->corner_count(), 54);
  const auto c = b->corners_board_m();
  EXPECT_DOUBLE_EQ(c[10].x(), 0.025);
  EXPECT_DOUBLE_EQ(c[10].y(), 0.025);
}

TEST(Board, ParsesAChArUcoBoard) {
  auto b = parse_board("charuco:5x7:0.04:0.02:DICT_6X6_250");
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_EQ(b->kind, BoardKind::kCharuco);
  EXPECT_EQ(b->corner_count(), 24);
  EXPECT_EQ(b->corners_board_m().size(), 24u);
}

TEST(Board, BadTextIsAParseErrorNamingTheInput) {
  for (const char* t : {"", "chessboard", "chessboard:9x:0.02", "chessboard:9x6:abc", "chessboard:9x6:-1",
                        "circles:4x11:0.02", "charuco:5x7:0.04", "charuco:5x7:0.04:0.05", "charuco:5x7:0.04:0.02:DICT_X"}) {
    auto b = parse_board(t);
    ASSERT_FALSE(b) << t;
    EXPECT_EQ(b.error().code, Error::kParse) << t;
    EXPECT_NE(b.error().message.find(t), std::string::npos) << b.error().message;
  }
}

TEST(Board, FindsAllCornersOfAnOpencvDocImage) {
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  cv::Mat img = cv::imread(std::string(testing::kOpencvDocData) + "/left01.jpg", cv::IMREAD_GRAYSCALE);
  auto obs = detect_board(img, BoardSpec{}, {}, "left01");
  ASSERT_TRUE(obs) << obs.error().message;
  EXPECT_EQ(obs->pixels_px.size(), 54u);
  EXPECT_EQ(obs->image_size, cv::Size(640, 480));
}

TEST(Board, ImageWithoutABoardIsBoardNotFound) {
  cv::Mat blank(480, 640, CV_8U, cv::Scalar(200));
  auto obs = detect_board(blank, BoardSpec{}, {}, "blank");
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().code, Error::kBoardNotFound);
  EXPECT_NE(obs.error().message.find("blank"), std::string::npos);
}

TEST(Board, EmptyImageIsInvalidInput) {
  auto obs = detect_board(cv::Mat(), BoardSpec{}, {}, "none");
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().code, Error::kInvalidInput);
}

TEST(Board, UnreadableFilesAreReportedAndSkipped) {
  std::vector<std::string> failures;
  auto v = detect_board_in_files({"/nonexistent/a.png"}, BoardSpec{}, {}, &failures);
  EXPECT_TRUE(v.empty());
  ASSERT_EQ(failures.size(), 1u);
  EXPECT_NE(failures[0].find("/nonexistent/a.png"), std::string::npos);
}

TEST(Board, GlobExpandsSorted) {
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto p = expand_glob(std::string(testing::kOpencvDocData) + "/left[0-9][0-9].jpg");
  ASSERT_EQ(p.size(), 13u);
  EXPECT_TRUE(std::is_sorted(p.begin(), p.end()));
  EXPECT_TRUE(expand_glob("/nonexistent/*.png").empty());
}

}  // namespace
}  // namespace argraph::calib
