#pragma once
// Builds levels of detail (build_levels_of_detail) on one worker thread, so that
// OcclusionRenderer::add_model need not wait ~0.4 s per 10k triangles for the measured
// errors. No GL here: the renderer uploads the results on its own thread.
//
// Jobs run one at a time in submission order; the thread starts with the first job. Thread-
// safety: every member may be called from any thread; results are handed out once each.
// The destructor cancels the job in progress (between two levels, see LodOptions::cancel),
// drops the queued ones and joins the thread.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include <argraph/render/level_of_detail.h>

namespace argraph::render::detail {

class LodBuilder {
 public:
  struct Finished {
    std::uint64_t job = 0;  // what submit() returned
    RenderResult<LevelsOfDetail> levels;
  };

  explicit LodBuilder(const LodOptions& options);
  LodBuilder(const LodBuilder&) = delete;
  LodBuilder& operator=(const LodBuilder&) = delete;
  ~LodBuilder();

  /// Queues the levels of one mesh (copies owned by the job); returns its number (1, 2, ...).
  std::uint64_t submit(std::vector<float> positions_m, std::vector<std::uint32_t> indices);
  /// The jobs finished since the last call, in submission order; never blocks.
  std::vector<Finished> take_finished();
  /// Blocks until every job submitted so far has finished, then as take_finished().
  std::vector<Finished> wait_all();
  /// Jobs submitted whose results have not been handed out yet.
  std::size_t unfinished() const;

 private:
  struct Job {
    std::uint64_t id = 0;
    std::vector<float> positions_m;
    std::vector<std::uint32_t> indices;
  };
  void run();

  LodOptions options_;
  std::atomic<bool> cancel_{false};
  mutable std::mutex mutex_;
  std::condition_variable wake_;  // a job queued, or stopping
  std::condition_variable done_;  // a job finished
  std::deque<Job> queue_;
  std::vector<Finished> finished_;
  std::uint64_t next_id_ = 1;
  std::size_t running_ = 0;  // 0 or 1: the job taken off the queue and not yet finished
  bool stop_ = false;
  std::thread thread_;  // last: started after everything it reads
};

}  // namespace argraph::render::detail
