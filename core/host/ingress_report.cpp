#include "host/ingress_report.h"

#include <vector>

namespace earmag::host {

std::string describe_loss(const msg::IngressDiagnostics& d) {
  std::vector<std::string> parts;
  const auto add = [&](unsigned long long n, const std::string& what) {
    if (n > 0) parts.push_back(std::to_string(n) + " " + what);
  };
  add(d.dds_lost(), "lost in DDS");
  add(d.dds_rejected_instances(), "rejected by DDS (instance limit)");
  add(d.dds_rejected_samples(), "rejected by DDS (sample limit)");
  add(d.dds_rejected_per_instance(), "rejected by DDS (per-instance limit)");
  if (d.over_capacity() > 0) {
    std::string ids;
    for (const auto& id : d.refused()) ids += (ids.empty() ? "" : ", ") + id.to_string();
    add(d.over_capacity(), "over capacity (" + std::to_string(d.capacity()) + "; refused " + ids + ")");
  }
  if (d.missing_packets() > 0) {
    std::string worst;
    for (size_t i = 0; i < d.worst().size() && i < 3; ++i)
      worst += (i ? ", " : "") + d.worst()[i].id().to_string() + " " +
               std::to_string(d.worst()[i].missing_packets());
    add(d.missing_packets(), "missing packets (worst " + worst + ")");
  }
  add(d.reordered_packets(), "packets out of order");
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : ", ") + p;
  return out;
}

}  // namespace earmag::host
