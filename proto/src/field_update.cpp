#include "siloflow/proto/field_update.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace siloflow::proto {
namespace {
using nlohmann::json;
// JSON has no NaN: a missing value travels as null
json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double num_of(const json& j, const char* k) {
  auto it = j.find(k);
  if (it == j.end()) throw std::invalid_argument(std::string("field_update: ") + k + " missing");
  if (it->is_null()) return std::numeric_limits<double>::quiet_NaN();
  return it->get<double>();
}

template <class T> std::vector<T> array_of(const MessageView& m, const char* name, std::size_t n) {
  const ArrayView* a = m.array(name);
  if (!a) throw std::invalid_argument(std::string("field_update: array ") + name + " missing");
  if (a->dtype != dtype_of<T>() || a->width != 1 || a->count != n)
    throw std::invalid_argument(std::string("field_update: array ") + name + " must be " + std::to_string(n) + " x " +
                                std::string(dtype_name(dtype_of<T>())));
  std::vector<T> v(n);
  if (n) std::memcpy(v.data(), a->data, n * sizeof(T));
  return v;
}
}  // namespace

MessageView field_update_message(const FieldUpdate& u, std::string& body) {
  const Fields& f = u.fields;
  json j = {{"run", json::parse(run_info_json(u.run))},
            {"run_ended", u.run_ended},
            {"dim", f.dim},
            {"r", f.r},
            {"z", f.z},
            {"r_half", f.r_half},
            {"z_half", f.z_half},
            {"kernel", f.kernel},
            {"kernel_width", f.kernel_width},
            {"snapshots_total", f.snapshots_total},
            {"snapshots_used", f.snapshots_used},
            {"transient_done", f.transient_done},
            {"transient_auto", f.transient_auto},
            {"transient_end", num(f.transient_end)},
            {"averaged_time", num(f.averaged_time)},
            {"W", num(f.W)},
            {"W_err", num(f.W_err)},
            {"W_grains", num(f.W_grains)},
            {"W_grains_err", num(f.W_grains_err)},
            {"crossed", f.crossed},
            {"outside", f.outside},
            {"batch_size", f.batch_size},
            {"batches", f.batches},
            {"last_seq", f.last_seq},
            {"gaps", f.gaps}};
  body = j.dump();
  MessageView m;
  m.kind = Kind::field_update;
  m.run_id = f.run_id;
  m.body = body;
  m.arrays = {ArrayView::of<double>("vz_mean", f.vz_mean),
              ArrayView::of<double>("vz_sem", f.vz_sem),
              ArrayView::of<double>("density_mean", f.density_mean),
              ArrayView::of<double>("density_sem", f.density_sem),
              ArrayView::of<double>("packing_mean", f.packing_mean),
              ArrayView::of<double>("flux_mean", f.flux_mean),
              ArrayView::of<double>("flux_sem", f.flux_sem),
              ArrayView::of<std::int64_t>("count", f.count),
              ArrayView::of<std::int64_t>("snaps_with_data", f.snapshots_with_data)};
  if (!f.vz_cov00.empty()) m.arrays.push_back(ArrayView::of<double>("vz_cov00", f.vz_cov00));
  return m;
}

FieldUpdate parse_field_update(const MessageView& m) {
  if (m.kind != Kind::field_update) throw std::invalid_argument("not a field_update message");
  const json j = json::parse(m.body.begin(), m.body.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw std::invalid_argument("field_update: body is not a JSON object");
  FieldUpdate u;
  try {
    u.run = parse_run_info(j.at("run").dump());
    u.run_ended = j.value("run_ended", false);
    Fields& f = u.fields;
    f.run_id = m.run_id;
    f.dim = j.at("dim").get<int>();
    f.r = j.at("r").get<std::vector<double>>();
    f.z = j.at("z").get<std::vector<double>>();
    f.r_half = j.at("r_half").get<double>();
    f.z_half = j.at("z_half").get<double>();
    f.kernel = j.at("kernel").get<std::string>();
    f.kernel_width = j.at("kernel_width").get<double>();
    f.snapshots_total = j.at("snapshots_total").get<std::int64_t>();
    f.snapshots_used = j.at("snapshots_used").get<std::int64_t>();
    f.transient_done = j.at("transient_done").get<bool>();
    f.transient_auto = j.at("transient_auto").get<bool>();
    f.transient_end = num_of(j, "transient_end");
    f.averaged_time = num_of(j, "averaged_time");
    f.W = num_of(j, "W");
    f.W_err = num_of(j, "W_err");
    f.W_grains = num_of(j, "W_grains");
    f.W_grains_err = num_of(j, "W_grains_err");
    f.crossed = j.at("crossed").get<std::int64_t>();
    f.outside = j.at("outside").get<std::int64_t>();
    f.batch_size = j.at("batch_size").get<std::int64_t>();
    f.batches = j.at("batches").get<std::int64_t>();
    f.last_seq = j.at("last_seq").get<std::int64_t>();
    f.gaps = j.at("gaps").get<std::int64_t>();
  } catch (const json::exception& e) { throw std::invalid_argument(std::string("field_update: ") + e.what()); }
  Fields& f = u.fields;
  const std::size_t n = f.bins();
  f.vz_mean = array_of<double>(m, "vz_mean", n);
  f.vz_sem = array_of<double>(m, "vz_sem", n);
  f.density_mean = array_of<double>(m, "density_mean", n);
  f.density_sem = array_of<double>(m, "density_sem", n);
  f.packing_mean = array_of<double>(m, "packing_mean", n);
  f.flux_mean = array_of<double>(m, "flux_mean", n);
  f.flux_sem = array_of<double>(m, "flux_sem", n);
  f.count = array_of<std::int64_t>(m, "count", n);
  f.snapshots_with_data = array_of<std::int64_t>(m, "snaps_with_data", n);
  if (m.array("vz_cov00")) f.vz_cov00 = array_of<double>(m, "vz_cov00", n);  // optional
  return u;
}

}  // namespace siloflow::proto
