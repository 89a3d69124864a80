# Sourced by the scripts that run another build beside this one.
# gateway_config_of BUILD_DIR: that build's own source tree's deploy/gateway.yaml (a
# release reads its own config format), or this tree's when the build does not say.
gateway_config_of() {
  local src
  src="$(sed -n 's/^CMAKE_HOME_DIRECTORY:INTERNAL=//p' "$1/CMakeCache.txt" 2>/dev/null || true)"
  if [ -n "$src" ] && [ -f "$src/deploy/gateway.yaml" ]; then echo "$src/deploy/gateway.yaml"; else echo "$root/deploy/gateway.yaml"; fi
}
