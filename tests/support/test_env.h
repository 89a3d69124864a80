// Paths and helpers shared by the host-level tests.
#pragma once

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <unistd.h>

namespace earmag::test {

inline std::string source_dir() { return EARMAG_SOURCE_DIR; }
inline std::string binary_dir() { return EARMAG_BINARY_DIR; }
inline std::string earmag_binary() { return binary_dir() + "/bin/earmag"; }
inline std::string test_plugin_dir() { return binary_dir() + "/test-plugins"; }
inline std::string plugin_dir() { return EARMAG_PLUGIN_BUILD_DIR; }
inline std::string loopback_profile() { return source_dir() + "/deploy/profiles/udp_loopback.xml"; }
inline std::string test_plugin(const std::string& name) {
  return test_plugin_dir() + "/libearmag_" + name + ".so";
}
// Each test binary has its own DDS domain (set by earmag_add_gtest).
constexpr unsigned kDomain = EARMAG_TEST_DOMAIN;

// Lets configs name test plugins by plain name (the config search path
// includes $EARMAG_PLUGIN_PATH).
inline void add_test_plugins_to_search_path() {
  setenv("EARMAG_PLUGIN_PATH", test_plugin_dir().c_str(), 1);
}

// Polls cond every 10 ms until true or timeout; returns the last result.
inline bool wait_until(const std::function<bool()>& cond, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return cond();
}

// A scratch directory removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "earmag-test-XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string write(const std::string& name, const std::string& text) const {
    const std::string p = path_ + "/" + name;
    std::ofstream(p) << text;
    return p;
  }

 private:
  std::string path_;
};

inline std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace earmag::test
