// Multi-process tests of `argraph launch` with the probe nodes of this folder.
#include <signal.h>

#include <gtest/gtest.h>

#include "launcher_process.h"

namespace argraph::launch::testing {
namespace {

std::string graph(const std::string& name) { return graphs_dir() + "/" + name; }

TEST(LaunchIntegration, NodeOutputLinesArePrefixedWithNodeName) {
  LauncherProcess l({graph("two_nodes.yaml")});
  auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 0) << l.output();
  const std::string out = l.output();
  EXPECT_FALSE(l.matching("^\\[talker\\] probe a started pid=[0-9]+ name=talker ns= "
                          "graph=launch_it_two$")
                   .empty())
      << out;
  EXPECT_FALSE(l.matching("^\\[/group/listener\\] probe b started pid=[0-9]+ name=listener "
                          "ns=/group graph=launch_it_two$")
                   .empty())
      << out;
  EXPECT_FALSE(l.matching("^\\[talker\\] message hi$").empty()) << out;
  EXPECT_FALSE(l.matching("^\\[talker\\] talker on stderr$").empty()) << out;
  EXPECT_FALSE(l.matching("^\\[talker\\] partial line without newline$").empty()) << out;
  EXPECT_FALSE(l.matching("^\\[talker\\] exiting with 0$").empty()) << out;
}

TEST(LaunchIntegration, NodesGetParamsRemapsEnvAndQosOnTheirCommandLine) {
  LauncherProcess l({graph("two_nodes.yaml"), "message:=overridden"});
  ASSERT_EQ(l.wait_exit(60), 0) << l.output();
  const std::string out = l.output();
  for (const char* want :
       {"^\\[talker\\] message overridden$", "^\\[talker\\] param rate=20$",
        "^\\[talker\\] param gains=\\[0.5,1.5\\]$", "^\\[talker\\] param ids=\\[1,2,3\\]$",
        "^\\[talker\\] param tags=\\[x,y\\]$", "^\\[talker\\] remap /out:=/chatter$",
        "^\\[talker\\] env PROBE_ENV=from_launch$", "^\\[talker\\] env ARGRAPH_NODE=talker$",
        "^\\[talker\\] env ARGRAPH_QOS=/chatter:reliability=reliable,history=1$",
        "^\\[/group/listener\\] env ARGRAPH_NODE=/group/listener$"}) {
    EXPECT_FALSE(l.matching(want).empty()) << want << "\n" << out;
  }
}

TEST(LaunchIntegration, RespawnRestartsUpToMaxTriesWithGrowingBackoff) {
  LauncherProcess l({graph("respawn.yaml")});
  auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 1) << "a node that keeps failing fails the graph\n" << l.output();
  auto starts = l.matching("^\\[flaky\\] probe a started");
  ASSERT_EQ(starts.size(), 4u) << "1 start + 3 restarts\n" << l.output();
  // Back-off 0.2, 0.4, 0.8 s (the load of the machine can only make the gaps longer).
  const double expected[] = {0.2, 0.4, 0.8};
  for (int i = 0; i < 3; ++i) {
    double gap_s = double(starts[i + 1].t_ns - starts[i].t_ns) * 1e-9;
    EXPECT_GE(gap_s, expected[i] * 0.9) << "gap " << i << "\n" << l.output();
  }
  EXPECT_FALSE(l.matching("restart 3/3 in 0.8 s").empty()) << l.output();
  EXPECT_FALSE(l.matching("after 3 restarts; giving up").empty()) << l.output();
}

TEST(LaunchIntegration, RequiredNodeExitStopsTheGraphWithNonZeroExit) {
  LauncherProcess l({graph("required.yaml"), "--grace", "3"});
  auto worker = l.node_pid("worker", 30);
  ASSERT_TRUE(worker) << l.output();
  auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 1) << l.output();
  EXPECT_TRUE(wait_gone(*worker, 5));
  EXPECT_FALSE(l.matching("required node 'boss' exited with code 5").empty()) << l.output();
  // Stopped in reverse start order: late before worker.
  auto late = l.wait_for("stopping node 'late'", 0);
  auto work = l.wait_for("stopping node 'worker'", 0);
  ASSERT_TRUE(late && work) << l.output();
  EXPECT_LE(late->t_ns, work->t_ns);
  EXPECT_FALSE(l.matching("^\\[worker\\] stopping on signal$").empty()) << l.output();
}

TEST(LaunchIntegration, SigtermToLauncherStopsEveryNodeAndExitsZero) {
  LauncherProcess l({graph("forever.yaml")});
  auto first = l.node_pid("first", 30);
  auto second = l.node_pid("second", 30);
  ASSERT_TRUE(first && second) << l.output();
  kill(l.pid(), SIGTERM);
  auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 0) << l.output();
  EXPECT_FALSE(process_alive(*first));
  EXPECT_FALSE(process_alive(*second));
  EXPECT_FALSE(l.matching("^\\[first\\] stopping on signal$").empty()) << l.output();
  EXPECT_FALSE(l.matching("^\\[second\\] stopping on signal$").empty()) << l.output();
}

TEST(LaunchIntegration, NodeIgnoringSigtermIsKilledAfterGrace) {
  LauncherProcess l({graph("forever.yaml"), "stubborn:=true", "--grace", "0.5"});
  auto second = l.node_pid("second", 30);
  ASSERT_TRUE(second) << l.output();
  ASSERT_TRUE(l.wait_for("started node 'second'", 30)) << l.output();
  kill(l.pid(), SIGINT);
  auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 1) << "a node that had to be killed is a failure\n" << l.output();
  EXPECT_FALSE(process_alive(*second));
  EXPECT_FALSE(l.matching("node 'second' did not stop within").empty()) << l.output();
}

TEST(LaunchIntegration, SigkillOfLauncherLeavesNoOrphanProcesses) {
  LauncherProcess l({graph("forever.yaml"), "stubborn:=true", "--grace", "0.5"});
  auto first = l.node_pid("first", 30);
  auto second = l.node_pid("second", 30);
  ASSERT_TRUE(first && second) << l.output();
  kill(l.pid(), SIGKILL);
  EXPECT_EQ(l.wait_exit(30), -SIGKILL);
  EXPECT_TRUE(wait_gone(*first, 20)) << "first survived the launcher";
  EXPECT_TRUE(wait_gone(*second, 20)) << "second (ignores SIGTERM) survived the launcher";
}

TEST(LaunchIntegration, SwappingExecByArgumentRunsTheOtherExecutable) {
  LauncherProcess a({graph("swap.yaml")});
  ASSERT_EQ(a.wait_exit(60), 0) << a.output();
  EXPECT_FALSE(a.matching("^\\[talker\\] probe a started").empty()) << a.output();
  LauncherProcess b({graph("swap.yaml"), "talker_exec:=launch_probe_b"});
  ASSERT_EQ(b.wait_exit(60), 0) << b.output();
  EXPECT_FALSE(b.matching("^\\[talker\\] probe b started").empty()) << b.output();
  EXPECT_FALSE(b.matching("^\\[talker\\] message swapped$").empty()) << b.output();
}

TEST(LaunchIntegration, DryRunPrintsCommandLinesAndStartsNothing) {
  LauncherProcess l({graph("two_nodes.yaml"), "--dry-run"});
  ASSERT_EQ(l.wait_exit(60), 0) << l.output();
  const std::string out = l.output();
  EXPECT_TRUE(l.matching("probe . started").empty()) << out;
  EXPECT_FALSE(l.matching("^graph: launch_it_two$").empty()) << out;
  EXPECT_FALSE(l.matching("^  command: " + bin("launch_probe_a") +
                          " --name talker --param message=hi --param run_s=0.5 --param rate=20 "
                          "--param gains=\\[0.5,1.5\\] --param ids=\\[1,2,3\\] "
                          "--param tags=\\[x,y\\] --param 'stderr_line=talker on stderr' "
                          "--remap /out:=/chatter$")
                   .empty())
      << out;
  EXPECT_FALSE(l.matching("^  env: PROBE_ENV=from_launch ARGRAPH_GRAPH=launch_it_two "
                          "ARGRAPH_NODE=talker ARGRAPH_QOS=/chatter:reliability=reliable,"
                          "history=1$")
                   .empty())
      << out;
}

TEST(LaunchIntegration, ParamsAreCheckedAgainstTheSchemaTheExecutablePrints) {
  LauncherProcess l({graph("bad_param.yaml")});
  auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 2) << l.output();
  const std::string f = graph("bad_param.yaml");
  EXPECT_NE(l.output().find(f + ":7:7: node 'talker' (exec 'launch_probe_a') has no parameter "
                                "'colour' (its parameters: crash, exit_code, gains, ids, "
                                "ignore_term, message, rate, run_s, stderr_line, tags)"),
            std::string::npos)
      << l.output();
  EXPECT_NE(l.output().find(f + ":8:13: parameter 'rate' of node 'talker': 500 is out of range "
                                "(expected 1 <= rate <= 100)"),
            std::string::npos)
      << l.output();
  EXPECT_NE(l.output().find(f + ":12:14: parameter 'run_s' of node 'other': expected double, "
                                "got 'soon'"),
            std::string::npos)
      << l.output();
  EXPECT_TRUE(l.matching("probe . started").empty()) << "nothing starts\n" << l.output();
}

TEST(LaunchIntegration, IncludedFilesStartTheirNodesWithTheArgumentsPassed) {
  LauncherProcess l({graph("with_include.yaml")});
  ASSERT_EQ(l.wait_exit(60), 0) << l.output();
  for (const char* want : {"^\\[camera_left\\] message camera left$",
                           "^\\[camera_right\\] message camera right$",
                           "^\\[camera_left\\] remap image:=/camera/left/image$",
                           "^\\[camera_right\\] param run_s=0.4$"}) {
    EXPECT_FALSE(l.matching(want).empty()) << want << "\n" << l.output();
  }
}

TEST(LaunchIntegration, MissingLaunchFileExitsTwoNamingTheFile) {
  LauncherProcess l({graph("no_such_file.yaml")});
  EXPECT_EQ(l.wait_exit(60), 2) << l.output();
  std::string want = graph("no_such_file.yaml");
  want += ": cannot open launch file '.*': No such file or directory$";
  EXPECT_FALSE(l.matching(want).empty()) << l.output();
}

TEST(LaunchIntegration, ArgumentWithoutColonEqualsIsRejected) {
  LauncherProcess l({graph("swap.yaml"), "talker_exec=launch_probe_b"});
  EXPECT_EQ(l.wait_exit(60), 2) << l.output();
  EXPECT_FALSE(l.matching("argument 'talker_exec=launch_probe_b': expected NAME:=VALUE").empty())
      << l.output();
}

TEST(LaunchIntegration, UndeclaredCommandLineArgumentIsAnError) {
  LauncherProcess l({graph("swap.yaml"), "talkr_exec:=launch_probe_b"});
  EXPECT_EQ(l.wait_exit(60), 2) << l.output();
  EXPECT_FALSE(l.matching("argument 'talkr_exec' given on the command line is not declared in "
                          "args \\(declared: talker_exec\\)")
                   .empty())
      << l.output();
}

}  // namespace
}  // namespace argraph::launch::testing
