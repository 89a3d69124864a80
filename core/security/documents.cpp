#include "security/documents.h"

#include "util/xml_escape.h"

#include <sstream>

namespace earmag::security {

namespace {

using util::xml_escape;

constexpr const char* kDomains = "<domains><id_range><min>0</min><max>232</max></id_range></domains>";

void topics_block(std::ostringstream& o, const char* element, const std::vector<std::string>& topics) {
  if (topics.empty()) return;
  o << "        <" << element << ">\n          <topics>\n";
  for (const auto& t : topics) o << "            <topic>" << xml_escape(t) << "</topic>\n";
  o << "          </topics>\n        </" << element << ">\n";
}

}  // namespace

std::string governance_xml() {
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       "<!-- earmag governance (earmag security init): every domain secured alike. -->\n"
       "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\">\n"
       "  <domain_access_rules>\n"
       "    <domain_rule>\n"
       "      " << kDomains << "\n"
       "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
       "      <enable_join_access_control>true</enable_join_access_control>\n"
       "      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>\n"
       "      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>\n"
       "      <rtps_protection_kind>NONE</rtps_protection_kind>\n"
       "      <topic_access_rules>\n"
       "        <topic_rule>\n"
       "          <topic_expression>*</topic_expression>\n"
       "          <enable_discovery_protection>true</enable_discovery_protection>\n"
       "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
       "          <enable_read_access_control>true</enable_read_access_control>\n"
       "          <enable_write_access_control>true</enable_write_access_control>\n"
       "          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>\n"
       "          <data_protection_kind>ENCRYPT</data_protection_kind>\n"
       "        </topic_rule>\n"
       "      </topic_access_rules>\n"
       "    </domain_rule>\n"
       "  </domain_access_rules>\n"
       "</dds>\n";
  return o.str();
}

std::string permissions_xml(const std::string& subject, const Role& role, const std::string& not_before,
                            const std::string& not_after) {
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       "<!-- earmag permissions (earmag security add), role "
    << xml_escape(role.name) << ": " << xml_escape(role.description) << " -->\n"
    << "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\">\n"
       "  <permissions>\n"
       "    <grant name=\"" << xml_escape(role.name) << "\">\n"
       "      <subject_name>" << xml_escape(subject) << "</subject_name>\n"
       "      <validity>\n"
       "        <not_before>" << not_before << "</not_before>\n"
       "        <not_after>" << not_after << "</not_after>\n"
       "      </validity>\n";
  if (!role.publish.empty() || !role.subscribe.empty()) {
    o << "      <allow_rule>\n        " << kDomains << "\n";
    topics_block(o, "publish", role.publish);
    topics_block(o, "subscribe", role.subscribe);
    o << "      </allow_rule>\n";
  }
  o << "      <default>DENY</default>\n"
       "    </grant>\n"
       "  </permissions>\n"
       "</dds>\n";
  return o.str();
}

}  // namespace earmag::security
