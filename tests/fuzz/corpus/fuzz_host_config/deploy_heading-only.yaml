# A host with only the heading stage: raw data and calibrations in, headings out.
# Run: build/bin/earmag run --config deploy/heading-only.yaml
host:
  id: gateway-heading
  domain_id: 0
  profile_file: profiles/udp_loopback.xml
  namespace: earmag
plugins:
  - plugin: heading
