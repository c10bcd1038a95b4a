#include <gtest/gtest.h>

#include <cmath>

#include "siloflow/sim/contact/damping.hpp"

using namespace siloflow::sim;

TEST(Damping, ElasticHasUnitRestitution) { EXPECT_NEAR(contact::hertz_restitution_of_c(0.0), 1.0, 1e-6); }
