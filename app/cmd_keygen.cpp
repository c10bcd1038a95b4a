// `siloflow keygen`: a CURVE key pair for endpoints beyond this machine (docs/deploy.md).
#include <spdlog/logger.h>

#include <filesystem>

#include "commands.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::app {

Command add_keygen(CLI::App& app) {
  auto out = std::make_shared<std::string>("siloflow-curve");
  app.add_option("--out", *out, "writes OUT.key (the pair; keep it secret) and OUT.pub (give it to clients)")
      ->capture_default_str();
  auto force = std::make_shared<bool>(false);
  app.add_flag("--force", *force, "replace an existing OUT.key (its clients then need the new OUT.pub)");
  return [out, force](Env& env) {
    // a prefix, not a directory: DIR/ or '' wrote the hidden files DIR/.key and DIR/.pub
    if (out->empty() || out->back() == '/' || std::filesystem::is_directory(*out))
      throw std::invalid_argument("--out '" + *out +
                                  "': give a file name prefix (it writes PREFIX.key and PREFIX.pub), not a directory");
    if (!*force && std::filesystem::exists(*out + ".key"))
      throw std::invalid_argument("--out " + *out + ": " + *out +
                                  ".key exists (a key pair in use would be lost); give another --out, or --force");
    const auto keys = proto::generate_curve_keys();
    proto::write_curve_keys(*out, keys);
    env.log.info(
        "wrote {0}.key (secret, mode 0600) and {0}.pub; start `siloflow collect --curve-key {0}.key` and "
        "give clients --set stream.server_key={0}.pub",
        *out);
    return 0;
  };
}

}  // namespace siloflow::app
