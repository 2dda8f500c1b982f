#pragma once
// A test guard that counts heap allocations (style: Drake's limit_malloc).
// Link alloc_counter.cpp into a test binary to replace the global operator
// new/delete; then
//   relayrig::testing::allocation_scope scope;  ...  EXPECT_EQ(scope.count(), 0);
#include <cstdint>

namespace relayrig::testing {

std::int64_t allocations_so_far();

class allocation_scope {
 public:
  allocation_scope() : start_(allocations_so_far()) {}
  std::int64_t count() const { return allocations_so_far() - start_; }

 private:
  std::int64_t start_;
};

}  // namespace relayrig::testing
