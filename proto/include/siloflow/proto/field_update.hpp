#pragma once
// Fields on the wire: a field_update message carries one run's Fields, its
// scalars and grid in a JSON body and each per-bin array as its own frame
// (docs/protocol.md). The run's RunInfo travels with it, so an analyzer that
// joins late has everything it needs from one message.
#include <string>

#include "siloflow/proto/fields.hpp"
#include "siloflow/proto/messages.hpp"

namespace siloflow::proto {

struct FieldUpdate {
  RunInfo run;
  Fields fields;
  bool run_ended = false;
};

// The message views point into `u` and `body`, which must outlive them.
MessageView field_update_message(const FieldUpdate& u, std::string& body);
// Throws std::invalid_argument naming the missing or inconsistent field/array.
FieldUpdate parse_field_update(const MessageView& m);

}  // namespace siloflow::proto
