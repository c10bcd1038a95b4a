#include "siloflow/study/monitor.hpp"

#include <fmt/format.h>
#include <httplib.h>
#include <sys/ioctl.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "guarded_server.hpp"
#include "monitor_page.hpp"  // generated from monitor/page.html: kMonitorPage

namespace siloflow::study {

namespace fs = std::filesystem;
using nlohmann::json;

std::optional<json> read_json_file(const fs::path& p) {
  // a regular file only: a directory in its place threw "basic_filebuf::underflow error reading the file"
  // from the view, which stopped the study (exit 1) after it had said it goes on
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  std::ifstream in(p);
  if (!in) return std::nullopt;
  try {
    return json::parse(in);
  } catch (const json::exception&) { return std::nullopt; }
}

std::string plus_minus(const json& j, const char* key, const char* f) {
  if (!j.is_object()) return "n/a";
  const auto v = j.find(key);
  const auto e = j.find(std::string(key) + "_err");
  if (v == j.end() || !v->is_number()) return "n/a";
  if (e == j.end() || !e->is_number()) return fmt::format(fmt::runtime(f), v->get<double>());
  return fmt::format(fmt::runtime(std::string(f) + " +- {:.2g}"), v->get<double>(), e->get<double>());
}

namespace {

std::string duration_text(double s) {
  if (!(s >= 0)) return "?";
  const auto t = static_cast<long>(s);
  if (t < 60) return fmt::format("{} s", t);
  if (t < 3600) return fmt::format("{} min {:02} s", t / 60, t % 60);
  return fmt::format("{} h {:02} min", t / 3600, (t % 3600) / 60);
}

std::string number(const json& j, const char* key, const char* f) {
  const auto v = j.is_object() ? j.find(key) : j.end();
  return v != j.end() && v->is_number() ? fmt::format(fmt::runtime(f), v->get<double>()) : "-";
}

}  // namespace

namespace {
std::string study_view_of(const fs::path& dir);
}

std::string activity_text(const fs::path& progress_file) {
  const auto p = read_json_file(progress_file);
  if (!p || !p->is_object()) return "";
  try {
    const std::string phase = p->value("phase", "");
    const json eta = p->value("eta_s", json(nullptr));
    const std::string left = eta.is_number() ? ", ETA " + duration_text(eta.get<double>()) : "";
    if (phase == "settle") return fmt::format("settle {:.0f} %{}", 100 * p->value("fraction", 0.0), left);
    if (phase == "discharge")
      return fmt::format("discharge {:.3g} of {:g} s{}", p->value("phase_time", 0.0), p->value("phase_length", 0.0),
                         left);
    return phase;
  } catch (const json::exception&) { return ""; }
}

std::string study_view(const fs::path& dir) {
  try {
    return study_view_of(dir);
  } catch (const json::exception& e) {  // valid JSON of another shape
    return fmt::format("{}: report.json or status.json is not what siloflow writes: {}\n", dir.string(), e.what());
  }
}

namespace {
std::string study_view_of(const fs::path& dir) {
  const auto status = read_json_file(dir / "status.json");
  const auto report = read_json_file(dir / "report.json");
  std::string out;
  if (status)
    out += fmt::format("study {}: {}{}, {}; collector {} (restarts: {})\n", status->value("study", "?"),
                       status->value("state", "?"),
                       status->value("activity", "").empty() ? "" : " (" + status->value("activity", "") + ")",
                       duration_text(status->value("elapsed_s", -1.0)),
                       status->value("/collector/running"_json_pointer, false) ? "up" : "down",
                       status->value("/collector/restarts"_json_pointer, 0));
  else
    out += fmt::format("{}: no study status (status.json); showing the report only\n", dir.string());

  // runs in the supervisor's order (by R), then any the report has beyond those
  std::vector<std::string> ids;
  std::map<std::string, json> st, rep;
  if (status && (*status)["runs"].is_array())
    for (const auto& r : (*status)["runs"]) ids.push_back(r.value("run_id", "")), st[ids.back()] = r;
  if (report && (*report)["runs"].is_array())
    for (const auto& r : (*report)["runs"]) {
      const std::string id = r.value("run_id", "");
      if (!st.count(id)) ids.push_back(id);
      rep[id] = r;
    }
  out += fmt::format("  {:<18} {:>5} {:<12} {:>7} {:>6}  {:<22} {:<22} {}\n", "run", "R/d", "state", "t [s]", "snaps",
                     "v_z(0,0) [m/s]", "W [kg/s]", "converged");
  for (const auto& id : ids) {
    const json s = st.count(id) ? st[id] : json::object();
    const json r = rep.count(id) ? rep[id] : json::object();
    std::string conv = "-";
    if (r.contains("converged"))
      conv = r.value("converged", false) ? "yes" : "no: " + r.value("convergence", std::string());
    else if (!s.value("activity", "").empty())
      conv = s.value("activity", "");  // no snapshot analysed yet: what the sim is doing (settle, ETA)
    if (conv.size() > 48) conv = conv.substr(0, 45) + "...";
    const std::string Rd = s.contains("R_d") ? number(s, "R_d", "{:g}") : number(r, "R_over_d", "{:.3g}");
    out += fmt::format("  {:<18} {:>5} {:<12} {:>7} {:>6}  {:<22} {:<22} {}\n", id, Rd, s.value("state", "-"),
                       number(r, "discharge_time", "{:.3f}"),
                       r.contains("snapshots") ? std::to_string(r.value("snapshots", 0)) : "-", plus_minus(r, "v0"),
                       plus_minus(r, "W", "{:.4e}"), conv);
  }
  if (report) {
    out += fmt::format("  g lambda = {} m/s^2   k2 = {}   collapse chi2/dof = {}", plus_minus(*report, "g_lambda"),
                       plus_minus(*report, "k2", "{:.3f}"), number(*report, "collapse_chi2_per_dof", "{:.3g}"));
    if (report->contains("converged"))
      out += report->value("converged", false) ? "   converged" : "   not converged yet";
    out += "\n";
  } else {
    out += "  (no report yet: the analyzer writes report.json once fields arrive)\n";
  }
  return out;
}
}  // namespace

TerminalView::TerminalView(bool in_place) : in_place_(in_place) {}

void TerminalView::show(const std::string& block) {
  std::string text = block;
  if (in_place_) {
    // a line wider than the terminal wraps and the cursor arithmetic below would be off: cut it
    winsize w{};
    if (::ioctl(1, TIOCGWINSZ, &w) == 0 && w.ws_col > 1) {
      std::string cut;
      std::istringstream in(block);
      for (std::string line; std::getline(in, line);) cut += line.substr(0, w.ws_col - 1) + "\n";
      text = cut;
    }
  }
  std::string s;
  if (in_place_ && lines_ > 0) s = fmt::format("\x1b[{}F\x1b[J", lines_);  // to the first line, clear below
  s += text;
  if (!s.empty() && s.back() != '\n') s += '\n';
  lines_ = 0;
  for (char c : text) lines_ += c == '\n';
  if (!text.empty() && text.back() != '\n') ++lines_;
  std::fputs(s.c_str(), stdout);
  if (!in_place_) std::fputs("\n", stdout);
  std::fflush(stdout);
}

const std::string& monitor_page() {
  static const std::string page(kMonitorPage);
  return page;
}

struct HttpMonitor::Impl {
  GuardedServer server;
  std::thread thread;
};

namespace {

// Sends the file NAME of `dir`, or a 404 with a JSON reason. Only a regular file that is
// itself in `dir` is served: a symbolic link (which could point anywhere: /etc/passwd) or
// anything else is refused as if absent.
void send_file(const fs::path& dir, const std::string& name, const char* type, httplib::Response& res) {
  res.set_header("Cache-Control", "no-store");
  const fs::path p = dir / name;
  std::error_code ec;
  const bool regular = fs::symlink_status(p, ec).type() == fs::file_type::regular &&
                       fs::equivalent(p.parent_path(), dir, ec) && p.filename() == name;
  std::ifstream in;
  if (regular) in.open(p, std::ios::binary);
  if (!regular || !in) {
    res.status = 404;
    res.set_content(json{{"error", name + " is not there yet"}}.dump(), "application/json");
    return;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  res.set_content(ss.str(), type);
}

}  // namespace

HttpMonitor::HttpMonitor(fs::path dir, const std::string& address) : impl_(std::make_unique<Impl>()) {
  const auto colon = address.rfind(':');
  int port = -1;
  try {
    if (colon != std::string::npos) port = std::stoi(address.substr(colon + 1));
  } catch (const std::exception&) {}
  if (colon == std::string::npos || colon == 0 || port < 0 || port > 65535)
    throw std::invalid_argument(
        fmt::format("--http {}: give HOST:PORT, e.g. 127.0.0.1:8470 (PORT 0: any free port)", address));
  const std::string host = address.substr(0, colon);
  local_ = host == "localhost" || host.starts_with("127.") || host == "::1" || host == "[::1]";
  auto& srv = impl_->server;
  // Idle or slow clients must not starve the others: a request's head must arrive within
  // 2 s of its connection, and until it has it holds no worker (guarded_server.hpp);
  // kHttpWorkers answer at once, each read of a body within 1 s, each write within 5 s
  srv.set_payload_max_length(1 << 16);
  srv.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(monitor_page(), "text/html; charset=utf-8");
  });
  for (const char* name : {"report.json", "fields.json", "status.json"})
    srv.Get(std::string("/") + name, [dir, name](const httplib::Request&, httplib::Response& res) {
      send_file(dir, name, "application/json; charset=utf-8",
                res);  // (exactly application/json: httplib brotli-compresses it, slowly)
    });
  srv.Get(R"(/plots/([A-Za-z0-9_.-]+\.png))", [dir](const httplib::Request& req, httplib::Response& res) {
    send_file(dir, req.matches[1].str(), "image/png", res);
  });
  port = srv.listen_on(host, port);
  if (port <= 0)
    throw std::runtime_error(
        fmt::format("--http {}: cannot listen there (port in use, or not an address of this "
                    "machine); give another, or --http off",
                    address));
  url_ = fmt::format("http://{}:{}/", host, port);
  impl_->thread = std::thread([this] { impl_->server.serve(kHttpWorkers); });
}

HttpMonitor::~HttpMonitor() {
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace siloflow::study
