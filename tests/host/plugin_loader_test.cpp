// Each way a file can fail to be a plugin gets its own kind and message.
#include "host/plugin_library.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

namespace earmag::host {
namespace {

LoadError load_error(const std::string& path) {
  LoadError e{LoadFailure::kMissingFile, ""};
  auto lib = PluginLibrary::open(path, &e);
  EXPECT_EQ(lib, nullptr) << path << " loaded";
  return e;
}

TEST(PluginLoader, MissingFile) {
  const auto e = load_error("/nonexistent/libearmag_x.so");
  EXPECT_EQ(e.kind, LoadFailure::kMissingFile);
  EXPECT_EQ(e.message, "plugin library not found: /nonexistent/libearmag_x.so");
}

TEST(PluginLoader, NotASharedObject) {
  test::TempDir dir;
  const std::string path = dir.write("libearmag_text.so", "this is not an ELF file\n");
  const auto e = load_error(path);
  EXPECT_EQ(e.kind, LoadFailure::kNotLoadable);
  EXPECT_EQ(e.message.find("cannot load plugin " + path + ": "), 0u) << e.message;
}

TEST(PluginLoader, NotAnEarmagPlugin) {
  const auto e = load_error(test::test_plugin("not_a_plugin"));
  EXPECT_EQ(e.kind, LoadFailure::kNotAPlugin);
  EXPECT_EQ(e.message, test::test_plugin("not_a_plugin") +
                           " is not an earmag plugin: it does not export earmag_plugin_entry");
}

TEST(PluginLoader, UnresolvedSymbolNamed) {
  const auto e = load_error(test::test_plugin("unresolved_symbol"));
  EXPECT_EQ(e.kind, LoadFailure::kNotLoadable);
  EXPECT_NE(e.message.find("earmag_symbol_that_does_not_exist"), std::string::npos) << e.message;
}

TEST(PluginLoader, AbiMismatch) {
  const auto e = load_error(test::test_plugin("abi_wrong_version"));
  EXPECT_EQ(e.kind, LoadFailure::kAbiMismatch);
  EXPECT_EQ(e.message, test::test_plugin("abi_wrong_version") +
                           ": plugin ABI mismatch: built for ABI 99, this host speaks ABI 4; "
                           "rebuild the plugin against the earmag SDK of this host");
}

TEST(PluginLoader, PluginRefusesAbi) {
  const auto e = load_error(test::test_plugin("abi_refuses"));
  EXPECT_EQ(e.kind, LoadFailure::kAbiMismatch);
  EXPECT_NE(e.message.find("refused plugin ABI version 4"), std::string::npos) << e.message;
}

// What a plugin built against an older SDK does: it answers only its own
// ABI. The host asks for the others to say which one that is.
TEST(PluginLoader, APluginOfAnOlderAbiIsRefusedNamingBoth) {
  const auto e = load_error(test::test_plugin("abi_older"));
  EXPECT_EQ(e.kind, LoadFailure::kAbiMismatch);
  EXPECT_EQ(e.message, test::test_plugin("abi_older") +
                           ": plugin ABI mismatch: built for ABI 3, this host speaks ABI 4; "
                           "rebuild the plugin against the earmag SDK of this host");
}

TEST(PluginLoader, AllMissingSymbolsInOneMessage) {
  const auto e = load_error(test::test_plugin("missing_symbols"));
  EXPECT_EQ(e.kind, LoadFailure::kMissingSymbols);
  EXPECT_EQ(e.message, test::test_plugin("missing_symbols") +
                           ": incomplete earmag plugin, missing: activate, on_data, on_timer");
}

TEST(PluginLoader, BrokenDeclarationsAllReported) {
  const auto e = load_error(test::test_plugin("bad_declarations"));
  EXPECT_EQ(e.kind, LoadFailure::kMissingSymbols);
  EXPECT_EQ(e.message, test::test_plugin("bad_declarations") +
                           ": incomplete earmag plugin, missing: inputs[0].topic; invalid: "
                           "params[0] (gain): unknown type 17, params[1] (limit): default '5' is "
                           "outside the declared range, params[2]: duplicate name 'limit', "
                           "outputs[0]: unknown type 'earmag::msg::NoSuchType'");
}

TEST(PluginLoader, RealPluginLoadsWithItsDeclarations) {
  auto lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_heading.so");
  ASSERT_TRUE(lib) << lib.error().message;
  const auto& t = (*lib)->table();
  EXPECT_STREQ(t.name, "heading");
  EXPECT_EQ(t.abi_version, EARMAG_PLUGIN_ABI_VERSION);
  EXPECT_EQ(t.output_count, 2u);
  EXPECT_STREQ(t.outputs[0].topic, "heading");
  EXPECT_STREQ(t.outputs[1].topic, "orientation");
  EXPECT_GT(t.param_count, 5u);
}

}  // namespace
}  // namespace earmag::host
