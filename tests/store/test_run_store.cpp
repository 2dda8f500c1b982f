// The run store keeps what a campaign writes and gives it back.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "store/run_store.hpp"

namespace relayrig::store {
namespace {

TEST(RunStore, RunPointsAndRecordsSurviveReopening) {
  const auto path = std::filesystem::temp_directory_path() / ("relayrig-store-" + std::to_string(::getpid()) + ".sqlite");
  std::filesystem::remove(path);
  std::int64_t id = 0;
  {
    run_store store(path.string());
    id = store.begin_run({"c-1", "bench", "scalar", "seed1-first-order", {{"delays_samples", {1, 3}}}});
    store.add_point(id, 0, {{"delay_samples", 1}, {"kp", 7.5}});
    store.add_point(id, 1, {{"delay_samples", 3}, {"kp", 4.4}});
    store.add_record(id, 0, "relay", {{"loop_output", {0.0, 0.1, 0.2}}});
    store.finish_run(id, "finished", {{"status", "finished"}});
  }
  run_store store(path.string());
  const auto runs = store.list_runs();
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0]["status"], "finished");
  EXPECT_EQ(runs[0]["points"], 2);
  const auto details = store.run_details(id);
  ASSERT_TRUE(details);
  EXPECT_EQ((*details)["points"][1]["kp"], 4.4);
  EXPECT_EQ((*details)["request"]["delays_samples"][1], 3);
  EXPECT_EQ((*store.record(id, 0, "relay"))["loop_output"][2], 0.2);
  EXPECT_FALSE(store.run_details(id + 1));
  EXPECT_FALSE(store.record(id, 5, "relay"));
  std::filesystem::remove(path);
}

TEST(RunStore, UnwritablePathIsAnErrorNamingIt) {
  try {
    run_store store("/nonexistent-dir/x.sqlite");
    FAIL();
  } catch (const store_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x.sqlite"), std::string::npos);
  }
}

}  // namespace
}  // namespace relayrig::store
