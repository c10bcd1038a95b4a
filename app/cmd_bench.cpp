#include <spdlog/logger.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "checks.hpp"
#include "commands.hpp"
#include "siloflow/collector/bench.hpp"
#include "siloflow/proto/stream_sink.hpp"
#include "siloflow/sim/bench.hpp"
#include "siloflow/sim/contact_batch.hpp"
#include "siloflow/sim/spec.hpp"

namespace siloflow::app {
namespace {

// The process's peak resident memory so far [bytes] (getrusage; Linux counts it in KiB).
double peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return 1024.0 * static_cast<double>(u.ru_maxrss);
}

}  // namespace

Command add_bench(CLI::App& app) {
  auto b = std::make_shared<sim::BenchSpec>();
  app.add_option("--dim", b->dim, "2 or 3")->check(CLI::IsMember({2, 3}))->capture_default_str();
  app.add_option("--particles", b->particles, "number of grains N (3D, N = 20000: the reference silo)")
      ->check(CLI::Range(std::int64_t{100}, std::int64_t{10000000000}))  // and at most what the memory holds
      ->capture_default_str();
  app.add_option("--steps", b->steps, "timed steps")->check(kPositive)->capture_default_str();
  app.add_option("--threads", b->threads, "OpenMP threads")->check(CLI::Range(1, 1024))->capture_default_str();
  app.add_option("--warmup", b->warmup_time, "simulated seconds of discharge before timing")
      ->check(kPositive)
      ->capture_default_str();
  app.add_option("--seed", b->seed, "fill seed")->capture_default_str();
  app.add_option("--sort-every", b->sort_every,
                 "timed run: re-order the grains along a Morton curve every this many list builds (0: never sorted)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  app.add_flag("--shuffle", b->shuffle,
               "put the grains in random order before timing (as a long run's re-insertions leave them)");
  app.add_flag("!--scalar", b->simd,
               "the scalar pair loop instead of the Hertz-Mindlin law in SIMD lanes (the same results bit for bit; "
               "for comparing the two)");
  app.add_option(
         "--prefetch-from", b->prefetch_from,
         "timed run: the pair loop prefetches the rows ahead from this many grains on (0: always; a count above "
         "--particles: never; the same results bit for bit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--state", b->state_file,
                 "time these grains (a state file, .csv or .h5, e.g. LIGGGHTS's steady state through "
                 "bench/liggghts/dump2state.py) in the silo --particles names, instead of a prepared state")
      ->check(CLI::ExistingFile);
  app.add_option("--state-warmup-steps", b->state_warmup_steps,
                 "with --state: untimed steps before timing (they build the contact histories)")
      ->check(kNonNegative)
      ->capture_default_str();
  const char* home = std::getenv("HOME");
  b->cache_dir = std::string(home ? home : ".") + "/.cache/siloflow/bench";
  app.add_option("--cache", b->cache_dir, "directory for prepared steady states ('' = none)")->capture_default_str();
  auto stream_to = std::make_shared<std::string>();
  app.add_option("--stream-to", *stream_to, "stream snapshots to this collector while timing (the cost of streaming)");
  app.add_option("--snapshot-every", b->snapshot_every, "with --stream-to: steps between snapshots")
      ->capture_default_str();
  auto contact_kernel = std::make_shared<bool>(false);
  app.add_flag("--contact-kernel", *contact_kernel,
               "time the contact kernel alone on work in cache (contacts per second per core: the ceiling)");
  auto kernel_bench = std::make_shared<sim::KernelBenchSpec>();
  app.add_option("--cluster", kernel_bench->cluster_grains,
                 "with --contact-kernel: grains of its FCC cluster (more put the same work out of cache, "
                 "Morton-ordered and prefetched from --prefetch-from on, as the step's)")
      ->check(CLI::Range(static_cast<std::int64_t>(32), static_cast<std::int64_t>(10000000000)))
      ->capture_default_str();
  auto collector_bench = std::make_shared<collector::CollectorBenchSpec>();
  auto collector_mode = std::make_shared<bool>(false);
  app.add_flag("--collector", *collector_mode,
               "time the collector instead (decode, bin, record; grains per second, one core)");
  app.add_option("--snapshots", collector_bench->snapshots, "with --collector: snapshots per stage")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--compression", collector_bench->compression, "with --collector: deflate level of the recording")
      ->check(CLI::Range(0, 9))
      ->capture_default_str();
  app.add_option("--kernel", collector_bench->kernel, "with --collector: box, lucy or gaussian")->capture_default_str();
  return [b, stream_to, collector_bench, collector_mode, contact_kernel, kernel_bench](Env& env) {
    spdlog::logger& log = env.log;
    // what this machine allows, as the sim's run.threads and particles.count (sim::validate)
    if (b->threads > sim::max_threads())
      throw std::invalid_argument("--threads " + std::to_string(b->threads) + ": must be at most " +
                                  std::to_string(sim::max_threads()) + " on this machine (4 x its " +
                                  std::to_string(sim::max_threads() / 4) + " cores)");
    if (b->particles > sim::max_grains())
      throw std::invalid_argument("--particles " + std::to_string(b->particles) + ": must be at most " +
                                  std::to_string(sim::max_grains()) +
                                  " on this machine (its memory at ~1 kB per grain)");
    if (!b->cache_dir.empty() && !*collector_mode && !*contact_kernel) {
      std::error_code ec;
      std::filesystem::create_directories(b->cache_dir, ec);
      if (!std::filesystem::is_directory(b->cache_dir))
        throw std::invalid_argument("--cache " + b->cache_dir + ": " +
                                    (std::filesystem::exists(b->cache_dir)
                                         ? std::string("not a directory")
                                         : "cannot make the directory (" + ec.message() + ")") +
                                    " (give a directory for prepared states, or '' for none)");
    }
    if (*contact_kernel) {
      kernel_bench->prefetch_from = b->prefetch_from;
      log.info("bench: the contact kernel alone on {} grains, one thread, {} s a part", kernel_bench->cluster_grains,
               kernel_bench->seconds);
      const auto r = sim::run_kernel_bench(*kernel_bench);
      nlohmann::json j{{"bench", "contact_kernel"},
                       {"cluster_grains", r.cluster_grains},
                       {"prefetch", r.prefetch},
                       {"law_contacts_per_second", r.law_contacts_per_second},
                       {"law_slip_fraction", r.slip_fraction},
                       {"pair_loop_contacts_per_second", r.pair_loop_contacts_per_second},
                       {"pair_loop_contacts", r.pair_loop_contacts},
                       {"simd_pair_loop_contacts_per_second", r.simd_pair_loop_contacts_per_second},
                       {"touching_entries", r.touching_entries},
                       {"contact_kernel", sim::contact_kernel_target()}};
      if (r.simd_law_contacts_per_second > 0)  // timed on the default cluster only
        j["simd_law_contacts_per_second"] = r.simd_law_contacts_per_second;
      std::printf("%s\n", j.dump().c_str());
      return 0;
    }
    if (*collector_mode) {
      collector_bench->dim = b->dim;
      collector_bench->particles = b->particles;
      const auto r = collector::run_collector_bench(*collector_bench);
      nlohmann::json j{{"bench", "collector"},
                       {"dim", b->dim},
                       {"particles", b->particles},
                       {"snapshots", collector_bench->snapshots},
                       {"kernel", collector_bench->kernel},
                       {"compression", collector_bench->compression},
                       {"bins", r.bins},
                       {"decode_grains_per_second", r.decode_grains_per_second},
                       {"bin_grains_per_second", r.bin_grains_per_second},
                       {"bins_default_region", r.bins_default},
                       {"bin_default_region_grains_per_second", r.bin_default_grains_per_second},
                       {"record_grains_per_second", r.record_grains_per_second},
                       {"total_grains_per_second", r.total_grains_per_second}};
      std::printf("%s\n", j.dump().c_str());
      return 0;
    }
    std::unique_ptr<proto::StreamSink> sink;
    if (!stream_to->empty()) {
      if (b->snapshot_every <= 0) throw std::invalid_argument("--stream-to needs --snapshot-every > 0");
      proto::StreamOptions so;
      so.endpoint = *stream_to;
      sink = std::make_unique<proto::StreamSink>(env.zmq, so, log);
    }
    const double rss0 = peak_rss_bytes();  // the program and its libraries, before any grain
    b->stop = &env.stop;
    sim::BenchResult r;
    try {
      r = sim::run_bench(*b, log, sink.get());
    } catch (const sim::BenchInterrupted& e) {
      log.warn("{}", e.what());
      return 130;
    }
    const double rss = peak_rss_bytes();
    nlohmann::json j{{"particle_steps_per_second", r.particle_steps_per_second},
                     {"particles", r.grains},
                     {"state_file", b->state_file},
                     {"steps", b->steps},
                     {"threads", b->threads},
                     {"dim", b->dim},
                     {"seconds", r.seconds},
                     {"dt", b->dt},
                     {"H_d", r.H_d},
                     {"R_d", r.R_d},
                     {"grains_in_silo", r.grains_in_silo},
                     {"flow_rate_grains_per_s", r.flow_rate_grains},
                     {"list_builds", r.list_builds},
                     {"neighbors_per_grain", r.neighbors_per_grain},
                     {"contacts_per_grain", r.contacts_per_grain},
                     {"contacts_per_second", r.contacts_per_second},
                     {"snapshots", r.snapshots},
                     {"sort_every", b->sort_every},
                     {"shuffled", b->shuffle},
                     {"simd", b->simd},
                     {"prefetch", r.prefetch},
                     {"contact_kernel", b->simd ? sim::contact_kernel_target() : "scalar"},
                     {"snapshot_every", b->snapshot_every},
                     // peak memory of the whole run (preparation included), and per grain
                     // over what the process held before the grains were made
                     {"peak_rss_mb", rss / 1048576.0},
                     {"peak_bytes_per_grain", (rss - rss0) / static_cast<double>(b->particles)}};
    std::printf("%s\n", j.dump().c_str());
    return 0;
  };
}

}  // namespace siloflow::app
