#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include "rsslam/core/worker_thread.h"

namespace rsslam {
namespace {

TEST(WorkerThread, RunsTasksInOrderOnOneOtherThread) {
  WorkerThread worker;
  std::vector<int> order;  // written by the worker only
  std::vector<std::future<std::thread::id>> ids;
  for (int i = 0; i < 50; ++i)
    ids.push_back(worker.Submit([&order, i] {
      order.push_back(i);
      return std::this_thread::get_id();
    }));
  const std::thread::id first = ids.front().get();
  EXPECT_NE(first, std::this_thread::get_id());
  for (size_t i = 1; i < ids.size(); ++i) EXPECT_EQ(ids[i].get(), first) << "task " << i;
  ASSERT_EQ(order.size(), 50u);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(order[i], i);
}

TEST(WorkerThread, AnExceptionGoesToItsFutureAndTheWorkerGoesOn) {
  WorkerThread worker;
  auto failing = worker.Submit([]() -> int { throw std::runtime_error("bad frame 7"); });
  auto next = worker.Submit([] { return 8; });
  EXPECT_THROW(
      {
        try {
          failing.get();
        } catch (const std::runtime_error& e) {
          EXPECT_STREQ(e.what(), "bad frame 7");
          throw;
        }
      },
      std::runtime_error);
  EXPECT_EQ(next.get(), 8);
}

TEST(WorkerThread, TheDestructorFinishesWhatWasSubmitted) {
  std::atomic<int> done{0};
  {
    WorkerThread worker;
    for (int i = 0; i < 5; ++i)
      worker.Submit([&done] {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        ++done;
      });
  }
  EXPECT_EQ(done.load(), 5);
}

}  // namespace
}  // namespace rsslam
