#include "bus/dispatch.hpp"

#include <cstring>
#include <exception>

namespace relayrig::bus {

const char* to_string(decode_status status) {
  switch (status) {
    case decode_status::ok: return "ok";
    case decode_status::foreign_fingerprint: return "foreign fingerprint";
    case decode_status::malformed: return "malformed";
  }
  return "?";
}

void message_dispatch::deliver(subscription_base& sub, const void* data, std::size_t size,
                               const message_info& info) noexcept {
  delivery st{};
  // decode does not throw, so whatever arrives here came from the handler.
  try {
    st = sub.deliver(data, size, info);
  } catch (const std::exception& e) {
    note_handler_error(e.what());
  } catch (...) {
    note_handler_error("an exception that is not a std::exception");
  }
  if (st.delivered()) return;
  if (st.decoded == decode_status::foreign_fingerprint) {
    ++pending_rejections_.foreign_fingerprint, ++total_rejections_.foreign_fingerprint;
  } else if (st.decoded == decode_status::malformed) {
    ++pending_rejections_.malformed, ++total_rejections_.malformed;
  } else {
    ++pending_rejections_.auth_refused, ++total_rejections_.auth_refused;
  }
  std::strncpy(last_rejected_channel_.data(), info.channel, last_rejected_channel_.size() - 1);
  last_rejected_kind_ = st;
}

void message_dispatch::note_handler_error(const char* what) noexcept {
  ++handler_errors_;
  std::strncpy(last_handler_error_.data(), what, last_handler_error_.size() - 1);
}

rejection_counts message_dispatch::take_rejections(std::string* last_channel, std::string* last_kind) {
  const rejection_counts r = pending_rejections_;
  pending_rejections_ = {};
  if (last_channel) *last_channel = last_rejected_channel_.data();
  if (last_kind)
    *last_kind = last_rejected_kind_.decoded != decode_status::ok ? to_string(last_rejected_kind_.decoded)
                                                                  : to_string(last_rejected_kind_.auth);
  return r;
}

auth_refusals message_dispatch::auth_refused() const {
  auth_refusals sum;
  for (const auto& s : subscriptions_) {
    if (!s->verifier) continue;
    const auth_refusals& r = s->verifier->refusals();
    sum.unauthenticated += r.unauthenticated, sum.wrong_key += r.wrong_key, sum.bad_mac += r.bad_mac;
    sum.replayed += r.replayed, sum.stale += r.stale;
  }
  return sum;
}

}  // namespace relayrig::bus
