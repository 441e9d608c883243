#pragma once
// The solvers' one worker pool: work(i) for i in [0, n) on up to `threads`
// threads (the calling one among them), each index once. Results go where
// work(i) puts them, so they do not depend on the threads. The first
// exception any work(i) throws is rethrown after every thread has joined;
// a thread that cannot be started leaves its share to the others.

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace iloc {
namespace solvers_internal {

template <class Work>
void ParallelFor(std::size_t n, int threads, const Work& work) {
  const std::size_t workers = std::max<std::size_t>(
      1, std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), n));
  std::atomic<std::size_t> next{0};
  std::mutex error_mutex;
  std::exception_ptr error;
  auto run = [&] {
    for (std::size_t i = next++; i < n; i = next++) {
      try {
        work(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  try {
    for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(run);
  } catch (...) {  // no thread for it: the others (and this one) do the work
  }
  run();
  for (std::thread& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace solvers_internal
}  // namespace iloc
