// DDS Security by role, as processes over loopback (issue 15, items 1-2): a
// gateway (`earmag run --security`, role gateway) fed by `earmag sim --live`
// (role simulator), probed by this test's own participants:
//   - a viewer reads headings, and cannot read raw/mag;
//   - a bridge cannot publish calibration;
//   - a participant without an identity discovers none of the gateway's
//     endpoints, receives no heading, and its forged calibration (the tag of
//     the authorised fitter, a higher version) is never applied;
//   - an identity of another CA receives nothing and the gateway says it
//     refused it; an expired identity is refused before joining, with a sentence;
//   - a capture of the loopback traffic holds none of the plaintext a sample
//     carries (a device id, a float pattern), while the same run unsecured does.
// The control run, unsecured with host.authority only, shows the forged
// calibration applied: without security it is what gets through.
//
// Runs in its own network namespace (CTest: `unshare -rn`), where it may open
// a packet socket on lo: nothing outside the test is captured or reached.
#include "dds/typed_endpoints.h"
#include "support/cli_runner.h"
#include "support/test_env.h"
#include "util/subprocess.h"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <linux/if_ether.h>
#include <linux/if_packet.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <mutex>
#include <set>
#include <thread>

namespace earmag {
namespace {

constexpr const char* kProbeDevice = "secprobe7/left";  // in the probe's MagBatch (key and payload)
constexpr float kProbeFloat = 1234.5677f;               // the probe's x_ut, a pattern no other sample has
constexpr uint32_t kForgedVersion = 4242;

// Brings lo up in this (new) network namespace.
bool loopback_up() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, "lo", IFNAMSIZ - 1);
  bool ok = ::ioctl(fd, SIOCGIFFLAGS, &ifr) == 0;
  if (ok && (ifr.ifr_flags & IFF_UP) == 0) {
    ifr.ifr_flags |= IFF_UP | IFF_RUNNING;
    ok = ::ioctl(fd, SIOCSIFFLAGS, &ifr) == 0;
  }
  ::close(fd);
  return ok;
}

// Every frame on lo while it lives (a packet socket; needs CAP_NET_RAW, which
// `unshare -rn` gives inside the namespace).
class LoopbackCapture {
 public:
  LoopbackCapture() {
    fd_ = ::socket(AF_PACKET, SOCK_RAW, htons(ETH_P_ALL));
    if (fd_ < 0) {
      error_ = std::string("packet socket: ") + std::strerror(errno) + " (run under `unshare -rn` or as root)";
      return;
    }
    sockaddr_ll addr{};
    addr.sll_family = AF_PACKET;
    addr.sll_protocol = htons(ETH_P_ALL);
    addr.sll_ifindex = static_cast<int>(if_nametoindex("lo"));
    timeval tv{0, 100000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      error_ = std::string("bind to lo: ") + std::strerror(errno);
      return;
    }
    thread_ = std::thread([this] {
      std::vector<char> buf(1 << 16);
      while (!stop_) {
        const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
        if (n <= 0) continue;
        std::lock_guard<std::mutex> lock(m_);
        if (bytes_.size() < (256u << 20)) bytes_.append(buf.data(), static_cast<size_t>(n));
        ++frames_;
      }
    });
  }
  ~LoopbackCapture() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (fd_ >= 0) ::close(fd_);
  }
  const std::string& error() const { return error_; }
  bool contains(const std::string& needle) {
    std::lock_guard<std::mutex> lock(m_);
    return bytes_.find(needle) != std::string::npos;
  }
  size_t frames() {
    std::lock_guard<std::mutex> lock(m_);
    return frames_;
  }

 private:
  int fd_ = -1;
  std::string error_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex m_;
  std::string bytes_;
  size_t frames_ = 0;
};

std::string float_bytes(float f) {
  std::string s(sizeof f, '\0');
  std::memcpy(s.data(), &f, sizeof f);  // CDR little-endian, as this machine
  return s;
}

// Headings seen by one reader: how many, per device, and the calibration versions.
struct HeadingLog {
  std::mutex m;
  size_t count = 0;
  size_t valid_left = 0;
  std::set<uint32_t> versions_left;
  void add(const msg::Heading& h) {
    std::lock_guard<std::mutex> lock(m);
    ++count;
    if (h.device_id() == "u0/left") {
      versions_left.insert(h.calibration_version());
      valid_left += h.valid() ? 1 : 0;
    }
  }
  size_t n() {
    std::lock_guard<std::mutex> lock(m);
    return count;
  }
  size_t valid() {
    std::lock_guard<std::mutex> lock(m);
    return valid_left;
  }
  bool saw_version(uint32_t v) {
    std::lock_guard<std::mutex> lock(m);
    return versions_left.count(v) > 0;
  }
};

class SecurityProcess : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ASSERT_TRUE(loopback_up()) << "cannot bring lo up: " << std::strerror(errno);
    dir_ = new test::TempDir();
    const std::string a = dir_->path() + "/authority";
    const std::string b = dir_->path() + "/foreign";
    auto ok = [](const test::CliResult& r) { return r.exit_code == 0 ? std::string() : r.err + r.out; };
    ASSERT_EQ(ok(test::run_cli({"security", "init", a})), "");
    ASSERT_EQ(ok(test::run_cli({"security", "init", b})), "");
    for (const auto& [name, role] : std::vector<std::pair<std::string, std::string>>{
             {"gw", "gateway"}, {"sim", "simulator"}, {"view", "viewer"}, {"bridge1", "bridge"},
             {"rec", "recorder"}, {"op", "operator"}})
      ASSERT_EQ(ok(test::run_cli({"security", "add", name, "--role", role, "--dir", a})), "") << name;
    ASSERT_EQ(ok(test::run_cli({"security", "add", "old", "--role", "viewer", "--dir", a, "--not-before",
                                "2020-01-01", "--days", "30"})),
              "");
    ASSERT_EQ(ok(test::run_cli({"security", "add", "alien", "--role", "viewer", "--dir", b})), "");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }

  static std::string identity(const std::string& name, const std::string& authority = "authority") {
    return dir_->path() + "/" + authority + "/identities/" + name;
  }

  // A participant of this test, secured as the identity unless it is empty.
  static std::unique_ptr<dds::DdsContext> participant(const std::string& identity_dir, std::string* error) {
    dds::ParticipantOptions o;
    o.domain_id = test::kDomain;
    o.profile_file = test::loopback_profile();
    o.participant_name = "security test";
    o.security_dir = identity_dir;
    auto ctx = dds::DdsContext::create(o);
    if (!ctx) {
      *error = ctx.error().message;
      return nullptr;
    }
    return std::move(*ctx);
  }

  // The gateway and the simulated users, secured or not.
  void start_gateway(bool secured) {
    std::vector<std::string> run = {test::earmag_binary(), "run", "--config",
                                    test::source_dir() + "/deploy/gateway.yaml", "--domain",
                                    std::to_string(test::kDomain), "--host-id", "secgw"};
    std::vector<std::string> sim = {test::earmag_binary(), "sim", "--live", "--domain",
                                    std::to_string(test::kDomain), "--users", "1", "--duration", "900",
                                    "--rate", "10", "--seed", "5"};
    if (secured) {
      run.insert(run.end(), {"--security", identity("gw")});
      sim.insert(sim.end(), {"--security", identity("sim")});
    }
    const std::string tag = secured ? "secured" : "plain";
    host_log_ = scratch_.path() + "/host-" + tag + ".err";
    auto host = Subprocess::start({run, scratch_.path() + "/host-" + tag + ".out", host_log_});
    ASSERT_TRUE(host) << host.error().message;
    host_ = std::make_unique<Subprocess>(std::move(*host));
    auto s = Subprocess::start({sim, scratch_.path() + "/sim.out", scratch_.path() + "/sim-" + tag + ".err"});
    ASSERT_TRUE(s) << s.error().message;
    sim_ = std::make_unique<Subprocess>(std::move(*s));
  }

  void TearDown() override {
    if (sim_) sim_->terminate(5);
    if (host_ && host_->running()) {
      EXPECT_EQ(host_->terminate(15), 0) << test::read_file(host_log_);
    }
  }

  // Headings into log through a reader on ctx.
  static std::unique_ptr<dds::DdsReader> read_headings(dds::DdsContext& ctx, HeadingLog& log) {
    auto r = dds::make_heading_reader(ctx, "earmag/heading",
                                                  [&log](const msg::Heading& h, int64_t) { log.add(h); });
    return r ? std::move(*r) : nullptr;
  }

  // The probe batch: a device id and a float pattern that only it carries.
  static msg::MagBatch probe_batch(uint32_t seq) {
    msg::MagBatch b;
    b.device_id(kProbeDevice);
    b.user_id("secprobe7");
    b.packet_sequence(seq);
    msg::MagSample s;
    s.sample_time_ns(1'000'000'000LL + seq * 10'000'000LL);
    s.x_ut(kProbeFloat);
    s.y_ut(kProbeFloat);
    s.z_ut(kProbeFloat);
    b.samples().push_back(s);
    return b;
  }

  // The forged calibration: the authorised fitter's tag, a higher version, offsets 5 µT off.
  static msg::Calibration forged() {
    msg::Calibration c;
    c.device_id("u0/left");
    c.version(kForgedVersion);
    c.state(msg::CALIBRATION_COMMITTED);
    c.fitter("offset_fit");
    c.offset_x_ut(5.0f);
    c.scale_ratio(1.0f);
    c.residual_deg(0.5f);
    return c;
  }

  static test::TempDir* dir_;
  test::TempDir scratch_;
  std::unique_ptr<Subprocess> host_;
  std::unique_ptr<Subprocess> sim_;
  std::string host_log_;
};

test::TempDir* SecurityProcess::dir_ = nullptr;

TEST_F(SecurityProcess, AnExpiredIdentityIsRefusedBeforeJoiningWithASentence) {
  std::string error;
  EXPECT_EQ(participant(identity("old"), &error), nullptr);
  EXPECT_NE(error.find("cert.pem: the certificate expired on 2020-01-31"), std::string::npos) << error;
  const auto r = test::run_cli({"echo", "heading", "--domain", std::to_string(test::kDomain), "--security",
                                identity("old"), "--count", "1", "--timeout", "5"});
  EXPECT_EQ(r.exit_code, 5) << r.err;
  EXPECT_NE(r.err.find("the certificate expired on"), std::string::npos) << r.err;
  const auto host = test::run_cli({"run", "--config", test::source_dir() + "/deploy/gateway.yaml", "--domain",
                                   std::to_string(test::kDomain), "--security", identity("old"), "--duration", "5"});
  EXPECT_EQ(host.exit_code, 5) << host.err;
  EXPECT_NE(host.err.find("cert.pem: the certificate expired on"), std::string::npos) << host.err;
  const auto c = test::run_cli({"security", "check", identity("old")});
  EXPECT_NE(c.exit_code, 0);
  EXPECT_NE(c.err.find("expired"), std::string::npos) << c.err;
}

TEST_F(SecurityProcess, EachRoleGetsItsTopicsAndNoOneElseGetsAnything) {
  LoopbackCapture capture;
  ASSERT_EQ(capture.error(), "");
  start_gateway(true);

  std::string error;
  auto viewer = participant(identity("view"), &error);
  ASSERT_NE(viewer, nullptr) << error;
  HeadingLog viewed;
  auto viewer_headings = read_headings(*viewer, viewed);
  ASSERT_NE(viewer_headings, nullptr);
  // A viewer reads headings, not raw data.
  auto raw = dds::make_typed_reader<msg::MagBatch>(*viewer, "earmag/raw/mag", [](const msg::MagBatch&, int64_t) {});
  ASSERT_FALSE(raw);
  EXPECT_NE(raw.error().message.find("not permitted by this identity's permissions"), std::string::npos)
      << raw.error().message;

  // A bridge writes raw data, not calibrations.
  auto bridge = participant(identity("bridge1"), &error);
  ASSERT_NE(bridge, nullptr) << error;
  auto bridge_cal = dds::TypedWriter<msg::Calibration>::create(*bridge, "earmag/calibration", "offset_fit");
  ASSERT_FALSE(bridge_cal);
  EXPECT_NE(bridge_cal.error().message.find("not permitted"), std::string::npos) << bridge_cal.error().message;
  auto probe = dds::TypedWriter<msg::MagBatch>::create(*bridge, "earmag/raw/mag");
  ASSERT_TRUE(probe) << probe.error().message;

  // No identity: the forger of the authorised fitter's tag.
  auto anon = participant("", &error);
  ASSERT_NE(anon, nullptr) << error;
  HeadingLog anon_viewed;
  auto anon_headings = read_headings(*anon, anon_viewed);
  auto anon_cal = dds::TypedWriter<msg::Calibration>::create(*anon, "earmag/calibration", "offset_fit");
  ASSERT_TRUE(anon_cal) << anon_cal.error().message;

  // Another CA's viewer.
  auto alien = participant(identity("alien", "foreign"), &error);
  ASSERT_NE(alien, nullptr) << error;
  HeadingLog alien_viewed;
  auto alien_headings = read_headings(*alien, alien_viewed);

  ASSERT_TRUE(test::wait_until([&] { return viewed.valid() >= 50 || !host_->running(); }, 90) &&
              host_->running())
      << "the secured viewer got " << viewed.n() << " headings; the host's log:\n"
      << test::read_file(host_log_);
  for (uint32_t i = 0; i < 50; ++i) {
    EXPECT_TRUE(anon_cal->write(forged()));
    EXPECT_TRUE(probe->write(probe_batch(i)));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const size_t before = viewed.n();
  ASSERT_TRUE(test::wait_until([&] { return viewed.n() > before + 100; }, 30));

  EXPECT_FALSE(viewed.saw_version(kForgedVersion)) << "the forged calibration was applied";
  EXPECT_EQ(anon_viewed.n(), 0u);
  EXPECT_EQ(anon_headings->matched_writers(), 0) << "the unauthenticated reader discovered the heading writer";
  EXPECT_EQ(anon_cal->raw().matched_readers(), 0) << "the unauthenticated writer discovered calibration readers";
  EXPECT_EQ(alien_viewed.n(), 0u);
  EXPECT_EQ(alien_headings->matched_writers(), 0);
  EXPECT_GE(probe->raw().matched_readers(), 1) << "the bridge's probe reached no reader";
  // A failed handshake is retried before it is given up: allow for a loaded machine.
  EXPECT_TRUE(test::wait_until([&] { return alien->refused_participants() > 0; }, 30))
      << "the foreign identity was not told it was refused";
  EXPECT_TRUE(test::wait_until(
      [&] { return test::read_file(host_log_).find("DDS Security refused participant") != std::string::npos; }, 30))
      << test::read_file(host_log_);

  // Rotation as docs/security.md has it: the viewer re-issued (--replace) joins the running
  // gateway with its new key and certificate; nothing on the gateway changes.
  ASSERT_EQ(test::run_cli({"security", "add", "view", "--role", "viewer", "--dir", dir_->path() + "/authority",
                           "--replace"})
                .exit_code,
            0);
  auto rotated = participant(identity("view"), &error);
  ASSERT_NE(rotated, nullptr) << error;
  HeadingLog rotated_viewed;
  auto rotated_headings = read_headings(*rotated, rotated_viewed);
  ASSERT_NE(rotated_headings, nullptr);
  EXPECT_TRUE(test::wait_until([&] { return rotated_viewed.n() >= 10; }, 20)) << "the rotated viewer got no heading";

  // An operator reads diagnostics, where the host counts whom it refused, and not headings.
  const std::string domain = std::to_string(test::kDomain);
  const auto status = test::run_cli({"status", "--domain", domain, "--security", identity("op"), "--json",
                                     "--wait", "4"});
  EXPECT_EQ(status.exit_code, 0) << status.err;
  EXPECT_NE(status.out.find("\"(dds security)\""), std::string::npos) << status.out;
  EXPECT_NE(status.out.find("dds:refused_participant"), std::string::npos) << status.out;
  const auto op_heading = test::run_cli({"echo", "heading", "--domain", domain, "--security", identity("op"),
                                         "--count", "1", "--timeout", "3"});
  EXPECT_EQ(op_heading.exit_code, 5) << op_heading.err;
  EXPECT_NE(op_heading.err.find("not permitted by this identity's permissions"), std::string::npos) << op_heading.err;

  // The wire: busy, and none of the plaintext a sample carries.
  EXPECT_GT(capture.frames(), 1000u);
  EXPECT_FALSE(capture.contains(kProbeDevice)) << "a device id travelled in clear";
  EXPECT_FALSE(capture.contains("u0/left"));
  EXPECT_FALSE(capture.contains(float_bytes(kProbeFloat) + float_bytes(kProbeFloat)));
  EXPECT_FALSE(capture.contains("earmag/heading")) << "discovery is not protected: a topic name in clear";
}

// The control: the same run unsecured. What the secured run withheld is on
// the wire, and the forged tag gets its calibration applied: host.authority
// alone stops accidents and replays, not a forger.
TEST_F(SecurityProcess, UnsecuredTheSameProbesGetThrough) {
  LoopbackCapture capture;
  ASSERT_EQ(capture.error(), "");
  start_gateway(false);
  std::string error;
  auto anon = participant("", &error);
  ASSERT_NE(anon, nullptr) << error;
  HeadingLog viewed;
  auto headings = read_headings(*anon, viewed);
  auto cal = dds::TypedWriter<msg::Calibration>::create(*anon, "earmag/calibration", "offset_fit");
  auto probe = dds::TypedWriter<msg::MagBatch>::create(*anon, "earmag/raw/mag");
  ASSERT_TRUE(cal && probe);
  ASSERT_TRUE(test::wait_until([&] { return viewed.valid() >= 50 || !host_->running(); }, 90) &&
              host_->running())
      << test::read_file(host_log_);
  // Until both have shown: the forged calibration can take effect before the
  // probe writer has matched the host's reader (its first samples then go
  // nowhere) or before the capture thread has read the probe's frame.
  const auto both_seen = [&] { return viewed.saw_version(kForgedVersion) && capture.contains(kProbeDevice); };
  for (uint32_t i = 0; i < 150 && !both_seen(); ++i) {
    EXPECT_TRUE(cal->write(forged()));
    EXPECT_TRUE(probe->write(probe_batch(i)));
    test::wait_until(both_seen, 0.2);
  }
  EXPECT_TRUE(viewed.saw_version(kForgedVersion));
  EXPECT_TRUE(capture.contains(kProbeDevice));
  EXPECT_TRUE(capture.contains(float_bytes(kProbeFloat) + float_bytes(kProbeFloat)));
  EXPECT_TRUE(capture.contains("earmag/heading"));
}

}  // namespace
}  // namespace earmag
