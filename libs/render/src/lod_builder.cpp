#include "lod_builder.h"

namespace argraph::render::detail {

LodBuilder::LodBuilder(const LodOptions& options) : options_(options) {
  options_.cancel = &cancel_;
}

LodBuilder::~LodBuilder() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    queue_.clear();
  }
  cancel_ = true;
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::uint64_t LodBuilder::submit(std::vector<float> positions_m,
                                 std::vector<std::uint32_t> indices) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::uint64_t id = next_id_++;
  queue_.push_back({id, std::move(positions_m), std::move(indices)});
  if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
  wake_.notify_one();
  return id;
}

std::vector<LodBuilder::Finished> LodBuilder::take_finished() {
  std::lock_guard<std::mutex> lock(mutex_);
  return std::move(finished_);
}

std::vector<LodBuilder::Finished> LodBuilder::wait_all() {
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return queue_.empty() && running_ == 0; });
  return std::move(finished_);
}

std::size_t LodBuilder::unfinished() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size() + running_ + finished_.size();
}

void LodBuilder::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [&] { return stop_ || !queue_.empty(); });
    if (stop_) return;
    Job job = std::move(queue_.front());
    queue_.pop_front();
    running_ = 1;
    lock.unlock();
    auto levels = build_levels_of_detail(job.positions_m, job.indices, options_);
    lock.lock();
    running_ = 0;
    finished_.push_back({job.id, std::move(levels)});
    done_.notify_all();
  }
}

}  // namespace argraph::render::detail
