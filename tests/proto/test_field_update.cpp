// field_update messages: a run's Fields and RunInfo survive the wire exactly,
// NaN (no data yet) included; a message missing an array is refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "siloflow/proto/field_update.hpp"
#include "siloflow/proto/sink.hpp"

namespace siloflow::proto {
namespace {

TEST(FieldsMsg, RoundTripThroughTheWire) {
  FieldUpdate u;
  u.run.run_id = "r9";
  u.run.dim = 2;
  u.run.aperture_radius = 6e-3;
  u.run_ended = true;
  Fields& f = u.fields;
  f.run_id = "r9";
  f.dim = 2;
  f.r = {0, 5e-4, 1e-3};
  f.z = {0, 5e-4};
  f.r_half = 5e-4;
  f.z_half = 7.5e-4;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  f.vz_mean = {-0.1, -0.09, nan, -0.2, -0.19, -0.01};
  f.vz_sem = {0.01, 0.01, nan, 0.02, 0.02, nan};
  f.density_mean = f.density_sem = f.packing_mean = f.flux_mean = f.flux_sem = {1, 2, 3, 4, 5, 6};
  f.count = {10, 20, 0, 40, 50, 60};
  f.snapshots_with_data = {1, 2, 0, 4, 5, 6};
  f.snapshots_total = 12;
  f.snapshots_used = 9;
  f.transient_end = 0.05;
  f.W = 0.12;
  f.W_err = nan;  // not estimable yet: travels as null
  f.batches = 3;
  std::string body;
  proto::MemorySink mem;
  mem.write(field_update_message(u, body));
  const auto msgs = mem.decoded();
  ASSERT_EQ(msgs.size(), 1u);
  const FieldUpdate back = parse_field_update(msgs[0]);
  EXPECT_TRUE(back.run_ended);
  EXPECT_EQ(back.run.aperture_radius, 6e-3);
  EXPECT_EQ(back.fields.r, f.r);
  EXPECT_EQ(back.fields.z, f.z);
  EXPECT_EQ(back.fields.count, f.count);
  EXPECT_EQ(back.fields.snapshots_used, 9);
  EXPECT_EQ(back.fields.W, 0.12);
  EXPECT_TRUE(std::isnan(back.fields.W_err));
  for (std::size_t i = 0; i < f.vz_mean.size(); ++i) {
    if (std::isnan(f.vz_mean[i]))
      EXPECT_TRUE(std::isnan(back.fields.vz_mean[i]));
    else
      EXPECT_EQ(back.fields.vz_mean[i], f.vz_mean[i]);
  }
  // the body is valid JSON without NaN
  EXPECT_EQ(body.find("NaN"), std::string::npos);
  // an array missing is named
  proto::MessageView m = field_update_message(u, body);
  m.arrays.pop_back();
  EXPECT_THROW(
      {
        try {
          parse_field_update(m);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("snaps_with_data"), std::string::npos);
          throw;
        }
      },
      std::invalid_argument);
}

}  // namespace
}  // namespace siloflow::proto
