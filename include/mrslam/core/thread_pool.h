/**
 * @file thread_pool.h
 * @brief A minimal persistent std::thread pool with a blocking parallelFor.
 */
#ifndef MRSLAM_CORE_THREAD_POOL_H
#define MRSLAM_CORE_THREAD_POOL_H

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace mrslam {

/**
 * @brief Runs fn(i) for i in [0, n) on the calling thread plus (threads - 1) workers.
 *
 * Indices are handed out dynamically, so the result must not depend on which thread runs
 * which index (the filter seeds every draw by particle index for this reason).
 */
class ThreadPool {
 public:
  /** @param threads total threads including the caller; values < 1 mean 1. */
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  /** @brief Calls fn(i) for every i in [0, n) and returns when all are done. fn must not throw. */
  void parallelFor(int n, const std::function<void(int)>& fn);

 private:
  void workerLoop();
  void runChunk(const std::function<void(int)>& fn, int n);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* job_ = nullptr;
  int job_n_ = 0;
  std::atomic<int> next_{0};
  int pending_ = 0;  // workers that have not finished the current job
  unsigned generation_ = 0;
  bool stop_ = false;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_THREAD_POOL_H
