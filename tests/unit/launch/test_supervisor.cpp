// run_graph() in-process on shell-script nodes: the Summary, prefixes, respawn accounting.
#include <fcntl.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include <argraph/launch/supervisor.h>

namespace argraph::launch {
namespace {
namespace fs = std::filesystem;

class SupervisorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/argraph_supervisor_test_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    out_path_ = dir_ + "/out.txt";
    err_path_ = dir_ + "/err.txt";
    out_fd_ = open(out_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    err_fd_ = open(err_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    ASSERT_GE(out_fd_, 0);
    ASSERT_GE(err_fd_, 0);
  }
  void TearDown() override {
    close(out_fd_);
    close(err_fd_);
    fs::remove_all(dir_);
  }

  /// A node whose executable is a shell script (it gets --name NAME as $1 $2).
  NodeSpec script_node(const std::string& name, const std::string& body) {
    std::string path = dir_ + "/" + name + ".sh";
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    fs::permissions(path, fs::perms::owner_all);
    NodeSpec n;
    n.name = name;
    n.exec = path;
    n.exec_path = path;
    return n;
  }

  SupervisorOptions options() const {
    SupervisorOptions o;
    o.out_fd = out_fd_;
    o.err_fd = err_fd_;
    o.grace_s = 2;
    o.clean_segments = false;
    return o;
  }

  static std::string slurp(const std::string& path) {
    std::ifstream in(path);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }

  std::string dir_, out_path_, err_path_;
  int out_fd_ = -1, err_fd_ = -1;
};

TEST_F(SupervisorTest, CleanExitsGiveAnOkSummaryAndPrefixedLines) {
  LaunchGraph g;
  g.graph = "unit_supervisor";
  g.nodes.push_back(script_node("one", "echo \"I am $2 in $ARGRAPH_GRAPH\"; echo oops >&2"));
  g.nodes.push_back(script_node("two", "printf 'no newline'"));
  auto s = run_graph(g, options());
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_TRUE(s->ok);
  EXPECT_EQ(s->exit_code(), 0);
  ASSERT_EQ(s->nodes.size(), 2u);
  EXPECT_EQ(s->nodes[0].starts, 1);
  EXPECT_EQ(s->nodes[0].last_exit_code, 0);
  const std::string out = slurp(out_path_);
  EXPECT_NE(out.find("[one] I am one in unit_supervisor\n"), std::string::npos) << out;
  EXPECT_NE(out.find("[two] no newline\n"), std::string::npos) << out;
  EXPECT_NE(slurp(err_path_).find("[one] oops\n"), std::string::npos) << slurp(err_path_);
}

TEST_F(SupervisorTest, FailingNodeIsRespawnedThenReportedAsFailed) {
  LaunchGraph g;
  g.graph = "unit_supervisor";
  NodeSpec n = script_node("flaky", "exit 4");
  n.respawn.enabled = true;
  n.respawn.max_tries = 2;
  n.respawn.backoff_s = 0.05;
  g.nodes.push_back(n);
  auto s = run_graph(g, options());
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_FALSE(s->ok);
  EXPECT_EQ(s->exit_code(), 1);
  EXPECT_EQ(s->nodes[0].starts, 3);
  EXPECT_EQ(s->nodes[0].last_exit_code, 4);
  EXPECT_TRUE(s->nodes[0].failed);
}

TEST_F(SupervisorTest, BackoffGrowsAfterQuickExitsAndResetsAfterAHealthyRun) {
  LaunchGraph g;
  g.graph = "unit_supervisor";
  NodeSpec quick = script_node("quick", "exit 1");
  quick.respawn = RespawnPolicy{true, 2, 0.05, 10, 2};
  NodeSpec steady = script_node("steady", "sleep 0.3; exit 1");
  steady.respawn = RespawnPolicy{true, 2, 0.05, 0.2, 2};
  g.nodes = {quick, steady};
  auto s = run_graph(g, options());
  ASSERT_TRUE(s) << s.error().message;
  const std::string err = slurp(err_path_);
  EXPECT_NE(err.find("node 'quick' exited with code 1; restart 2/2 in 0.1 s"), std::string::npos)
      << err;
  EXPECT_NE(err.find("node 'steady' exited with code 1; restart 2/2 in 0.05 s"),
            std::string::npos)
      << err;
}

TEST_F(SupervisorTest, RequiredNodeEndStopsTheOthers) {
  LaunchGraph g;
  g.graph = "unit_supervisor";
  g.nodes.push_back(script_node("sleeper", "exec sleep 30"));
  NodeSpec boss = script_node("boss", "sleep 0.2; exit 0");
  boss.required = true;
  g.nodes.push_back(boss);
  auto s = run_graph(g, options());
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_TRUE(s->ok) << "a required node that exits 0 ends the graph cleanly";
  EXPECT_EQ(s->reason, "required node 'boss' exited with code 0");
  EXPECT_EQ(s->nodes[0].last_signal, SIGTERM);
  EXPECT_FALSE(s->nodes[0].failed);
}

TEST_F(SupervisorTest, MissingExecutableCountsAsAFailedStart) {
  LaunchGraph g;
  g.graph = "unit_supervisor";
  NodeSpec n;
  n.name = "ghost";
  n.exec_path = dir_ + "/does_not_exist";
  g.nodes.push_back(n);
  auto s = run_graph(g, options());
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_FALSE(s->ok);
  EXPECT_EQ(s->nodes[0].last_exit_code, 127);
  EXPECT_NE(slurp(err_path_).find("cannot start node 'ghost'"), std::string::npos);
}

TEST(SupervisorOptions, RejectsNonPositiveGrace) {
  SupervisorOptions o;
  o.grace_s = 0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("grace_s"), std::string::npos);
  EXPECT_FALSE(run_graph(LaunchGraph{}, o));
}

}  // namespace
}  // namespace argraph::launch
