#include "dds/dds_context.h"

#include "dds/cdr_passthrough_type.h"
#include "dds/qos.h"
#include "msgs/message_catalog.h"
#include "security/identity_store.h"

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/common/InstanceHandle.h>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/ContentFilteredTopic.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <fastdds/rtps/participant/ParticipantDiscoveryInfo.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <set>
#include <cstdlib>
#include <filesystem>

namespace earmag::dds {

namespace fdds = eprosima::fastdds::dds;
using ReturnCode = eprosima::fastrtps::types::ReturnCode_t;

namespace {

int64_t to_ns(const eprosima::fastrtps::rtps::Time_t& t) {
  return static_cast<int64_t>(t.seconds()) * 1000000000LL + static_cast<int64_t>(t.nanosec());
}

// Profiles are loaded explicitly; a DEFAULT_FASTRTPS_PROFILES.xml lying in the
// working directory (or named by FASTRTPS_DEFAULT_PROFILES_FILE) must never
// change a deployment silently. Must run before the factory first loads.
void forbid_implicit_profiles() {
  static const bool done = [] {
    setenv("SKIP_DEFAULT_XML_FILE", "1", 1);
    // Fast DDS would still load the file this variable names.
    if (const char* f = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE")) {
      std::fprintf(stderr, "earmag: ignoring FASTRTPS_DEFAULT_PROFILES_FILE=%s (profiles are named explicitly)\n", f);
      unsetenv("FASTRTPS_DEFAULT_PROFILES_FILE");
    }
    return true;
  }();
  (void)done;
}

// The writer's GUID as a WriterKey, from discovery's GUID or a sample's publication handle.
WriterKey key_of(const eprosima::fastrtps::rtps::GUID_t& g) {
  WriterKey k{};
  std::copy(std::begin(g.guidPrefix.value), std::end(g.guidPrefix.value), k.begin());
  std::copy(std::begin(g.entityId.value), std::end(g.entityId.value), k.begin() + 12);
  return k;
}

WriterKey key_of(const fdds::InstanceHandle_t& h) {
  eprosima::fastrtps::rtps::GUID_t g;
  eprosima::fastrtps::rtps::iHandle2GUID(g, h);
  return key_of(g);
}

}  // namespace

// Remote writers' tags, as discovery announces them; DDS Security's verdicts on remote participants.
class DdsContext::Discovery : public fdds::DomainParticipantListener {
 public:
  explicit Discovery(WriterTags& tags) : tags_(tags) {}

#if HAVE_SECURITY
  void onParticipantAuthentication(fdds::DomainParticipant*,
                                   eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override {
    if (info.status != eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::UNAUTHORIZED_PARTICIPANT) return;
    std::lock_guard<std::mutex> lock(mutex_);
    ++refused_;
    std::string prefix;
    char hex[3];
    for (auto b : info.guid.guidPrefix.value) {
      std::snprintf(hex, sizeof hex, "%02x", b);
      prefix += hex;
    }
    // Fast DDS retries a handshake: say it once per participant, for the first
    // 64 (a scanner making up new ones must not grow this set; all are counted).
    if (said_.size() < 64 && said_.insert(prefix).second)
      std::fprintf(stderr,
                   "earmag: DDS Security refused participant %s: authentication failed (no identity, an "
                   "identity of another CA or expired, or not permitted on this domain)\n",
                   prefix.c_str());
  }
#endif
  uint64_t refused() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return refused_;
  }

  void on_publisher_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using Status = eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERY_STATUS;
    const WriterKey key = key_of(info.info.guid());
    switch (info.status) {
      case Status::DISCOVERED_WRITER:
      case Status::CHANGED_QOS_WRITER:
        tags_.set(key, tag_from_user_data(info.info.m_qos.m_userData.data_vec()));
        break;
      default:  // REMOVED_WRITER, IGNORED_WRITER
        tags_.erase(key);
        break;
    }
  }

 private:
  WriterTags& tags_;
  mutable std::mutex mutex_;
  uint64_t refused_ = 0;
  std::set<std::string> said_;
};

// ---- reader -----------------------------------------------------------------

class DdsReader::Listener : public fdds::DataReaderListener {
 public:
  explicit Listener(DdsReader* owner) : owner_(owner) {}

  void on_data_available(fdds::DataReader* reader) override {
    CdrSample sample;
    fdds::SampleInfo info;
    while (reader->take_next_sample(&sample, &info) == ReturnCode::RETCODE_OK) {
      if (!info.valid_data) continue;  // disposal / unregistration notices carry no data
      static const std::string kNotIdentified;
      const std::string writer =
          owner_->identify_writers_ ? owner_->ctx_->writer_tags_.find(key_of(info.publication_handle)) : kNotIdentified;
      owner_->callback_(Sample{sample.bytes, to_ns(info.source_timestamp), writer});
    }
  }
  void on_sample_lost(fdds::DataReader*, const fdds::SampleLostStatus& s) override {
    owner_->lost_ += static_cast<uint64_t>(s.total_count_change);
  }
  void on_sample_rejected(fdds::DataReader*, const fdds::SampleRejectedStatus& s) override {
    const auto n = static_cast<uint64_t>(s.total_count_change);
    switch (s.last_reason) {
      case fdds::REJECTED_BY_INSTANCES_LIMIT: owner_->rejected_instances_ += n; break;
      case fdds::REJECTED_BY_SAMPLES_PER_INSTANCE_LIMIT: owner_->rejected_per_instance_ += n; break;
      default: owner_->rejected_samples_ += n; break;  // REJECTED_BY_SAMPLES_LIMIT
    }
  }

 private:
  DdsReader* owner_;
};

DdsReader::DdsReader(DdsContext* ctx, std::string topic, Callback cb, bool identify_writers)
    : ctx_(ctx), listener_(std::make_unique<Listener>(this)), topic_(std::move(topic)),
      callback_(std::move(cb)), identify_writers_(identify_writers) {}

DdsReader::~DdsReader() {
  if (reader_ != nullptr) ctx_->delete_reader(reader_);
}

Status DdsReader::enable() {
  if (reader_->enable() != ReturnCode::RETCODE_OK)
    return make_error("cannot enable DDS reader on '" + topic_ + "'" + ctx_->denial());
  return Status::Ok();
}

DdsReader::Loss DdsReader::loss() const {
  Loss l;
  l.lost = lost_.load();
  l.rejected_instances = rejected_instances_.load();
  l.rejected_samples = rejected_samples_.load();
  l.rejected_per_instance = rejected_per_instance_.load();
  return l;
}

int DdsReader::matched_writers() const {
  fdds::SubscriptionMatchedStatus s;
  reader_->get_subscription_matched_status(s);
  return s.current_count;
}

// ---- writer -----------------------------------------------------------------

DdsWriter::~DdsWriter() { ctx_->delete_writer(writer_); }

Status DdsWriter::write(const uint8_t* cdr, size_t size) {
  CdrSample sample;
  sample.bytes.assign(cdr, cdr + size);
  if (!writer_->write(&sample))
    return make_error("DDS write on '" + topic_ + "' failed (" + std::to_string(size) +
                      " bytes; malformed CDR or resources exhausted)");
  return Status::Ok();
}

int DdsWriter::matched_readers() const {
  fdds::PublicationMatchedStatus s;
  writer_->get_publication_matched_status(s);
  return s.current_count;
}

// ---- context ----------------------------------------------------------------

Result<std::unique_ptr<DdsContext>> DdsContext::create(const ParticipantOptions& options) {
  if (options.domain_id > 232)
    return make_error("DDS domain id " + std::to_string(options.domain_id) +
                      " is out of range (0..232)");
  if (!options.shard.valid())
    return make_error("shard " + shard_expression(options.shard) + " is not a shard (1 <= count <= " +
                      std::to_string(kMaxShards) + ", index below count)");
  if (options.profile_file.empty())
    return make_error("no DDS profile file given (deploy/profiles/udp_loopback.xml is the default)");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(options.profile_file, ec))
    return make_error("DDS profile file not found: " + options.profile_file);

  forbid_implicit_profiles();
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  if (factory->load_XML_profiles_file(options.profile_file) != ReturnCode::RETCODE_OK)
    return make_error("cannot load DDS profile file " + options.profile_file +
                      " (invalid Fast DDS XML; see the Fast DDS log above)");
  fdds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(options.profile_name, qos) !=
      ReturnCode::RETCODE_OK)
    return make_error("DDS profile file " + options.profile_file +
                      " has no participant profile named '" + options.profile_name + "'");
  qos.name(options.participant_name.empty() ? "earmag" : options.participant_name);
  if (options.lease_s > 0) {
    auto& discovery = qos.wire_protocol().builtin.discovery_config;
    discovery.leaseDuration = eprosima::fastrtps::Duration_t(options.lease_s);
    discovery.leaseDuration_announcementperiod = eprosima::fastrtps::Duration_t(options.lease_s / 4);
  }
  std::string security_summary;
  if (!options.security_dir.empty()) {
    // Checked here, before Fast DDS sees the files: an expired or foreign
    // identity is one sentence naming the file, not a failed handshake later.
    auto sec = security::load_identity(options.security_dir, std::time(nullptr));
    if (!sec) return sec.error();
    for (const auto& [name, value] : sec->properties) qos.properties().properties().emplace_back(name, value);
    security_summary = sec->summary;
  }

  std::unique_ptr<DdsContext> ctx(new DdsContext(options));
  ctx->security_summary_ = security_summary;
  // Discovery callbacks only (writers' tags); every status goes to the entities' own listeners.
  ctx->participant_ = factory->create_participant(options.domain_id, qos, ctx->discovery_.get(),
                                                  fdds::StatusMask::none());
  if (ctx->participant_ == nullptr)
    return make_error("cannot create a DDS participant on domain " +
                      std::to_string(options.domain_id) + " with profile '" +
                      options.profile_name + "' from " + options.profile_file +
                      (security_summary.empty() ? "" : " and DDS Security " + security_summary +
                                                             " (see the Fast DDS log above)"));
  // Every participant knows the shard filter, so its writers send a sample
  // only to the host whose shard it is in (dds/user_shard.h).
  if (!register_user_shard_filter(ctx->participant_))
    return make_error("cannot register the user shard content filter with the DDS participant");
  ctx->publisher_ = ctx->participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  // Readers start disabled when asked (DdsReader::enable), so a host can open
  // a plugin's inputs at configure and let samples in only once it is active.
  fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
  sub_qos.entity_factory().autoenable_created_entities = false;
  ctx->subscriber_ = ctx->participant_->create_subscriber(sub_qos);
  if (ctx->publisher_ == nullptr || ctx->subscriber_ == nullptr)
    return make_error("cannot create DDS publisher/subscriber");
  ctx->description_ = "domain " + std::to_string(options.domain_id) + ", profile '" +
                      options.profile_name + "' from " +
                      std::filesystem::absolute(options.profile_file).lexically_normal().string() +
                      (security_summary.empty() ? "" : ", secured as " + security_summary);
  return ctx;
}

DdsContext::DdsContext(ParticipantOptions options)
    : options_(std::move(options)), discovery_(std::make_unique<Discovery>(writer_tags_)) {}

uint64_t DdsContext::refused_participants() const { return discovery_->refused(); }

std::string DdsContext::denial() const {
  return secured() ? ": not permitted by this identity's permissions (" + security_summary_ + ")" : std::string();
}

DdsContext::~DdsContext() {
  if (participant_ == nullptr) return;
  // Endpoints still alive here would later delete entities through a freed
  // context: a programming error of the owner, stopped here where it is visible.
  if (live_endpoints_ != 0) {
    std::fprintf(stderr, "earmag: programming error: %d DDS endpoints outlive their context\n",
                 live_endpoints_);
    std::abort();
  }
  participant_->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

Result<fdds::Topic*> DdsContext::topic_for(const std::string& topic, const std::string& type_name) {
  auto it = topics_.find(topic);
  if (it != topics_.end()) {
    if (it->second->get_type_name() != type_name)
      return make_error("topic '" + topic + "' already carries " + it->second->get_type_name() +
                        ", not " + type_name);
    return it->second;
  }
  const msgs::MessageType* info = msgs::find_type(type_name);
  if (info == nullptr) return make_error("unknown message type '" + type_name + "'");
  if (participant_->find_type(type_name).empty()) {
    fdds::TypeSupport ts(new CdrPassthroughType(info->make_type_support()));
    if (ts.register_type(participant_) != ReturnCode::RETCODE_OK)
      return make_error("cannot register DDS type " + type_name);
  }
  fdds::Topic* t = participant_->create_topic(topic, type_name, fdds::TOPIC_QOS_DEFAULT);
  if (t == nullptr) return make_error("cannot create DDS topic '" + topic + "'");
  topics_[topic] = t;
  return t;
}

Result<fdds::TopicDescription*> DdsContext::read_view(const std::string& topic, const std::string& type_name) {
  auto t = topic_for(topic, type_name);
  if (!t) return t.error();
  if (options_.shard.everyone() || !split_by_shard(msgs::find_type(type_name)->key)) return *t;
  auto it = shard_views_.find(topic);
  if (it != shard_views_.end()) return it->second;
  fdds::ContentFilteredTopic* view = participant_->create_contentfilteredtopic(
      topic + "#shard" + shard_expression(options_.shard), *t, shard_expression(options_.shard), {},
      kUserShardFilter);
  if (view == nullptr) return make_error("cannot create the shard's view of DDS topic '" + topic + "'");
  shard_views_[topic] = view;
  return view;
}

Result<std::unique_ptr<DdsWriter>> DdsContext::create_writer(const std::string& topic,
                                                             const std::string& type_name,
                                                             const std::string& writer_tag) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto t = topic_for(topic, type_name);
  if (!t) return t.error();
  auto qos = writer_qos(*msgs::find_type(type_name), options_.capacity,
                        publisher_->get_default_datawriter_qos(), options_.ownership_strength);
  if (!writer_tag.empty()) qos.user_data().data_vec(writer_user_data(writer_tag));
  fdds::DataWriter* w = publisher_->create_datawriter(*t, qos);
  if (w == nullptr)
    return make_error("cannot create DDS writer on '" + topic + "'" + denial());
  // Known before its first sample can reach a local reader.
  writer_tags_.set(key_of(w->guid()), writer_tag);
  ++live_endpoints_;
  return std::unique_ptr<DdsWriter>(new DdsWriter(this, w, topic));
}

Result<std::unique_ptr<DdsReader>> DdsContext::create_reader(const std::string& topic,
                                                             const std::string& type_name,
                                                             DdsReader::Callback callback,
                                                             bool enabled, bool identify_writers) {
  std::unique_ptr<DdsReader> reader;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto t = read_view(topic, type_name);
    if (!t) return t.error();
    reader.reset(new DdsReader(this, topic, std::move(callback), identify_writers));
    const auto qos = reader_qos(*msgs::find_type(type_name), options_.capacity,
                                subscriber_->get_default_datareader_qos());
    fdds::StatusMask mask = fdds::StatusMask::data_available() << fdds::StatusMask::sample_lost()
                            << fdds::StatusMask::sample_rejected();
    reader->reader_ = subscriber_->create_datareader(*t, qos, reader->listener_.get(), mask);
    if (reader->reader_ == nullptr) return make_error("cannot create DDS reader on '" + topic + "'" + denial());
    ++live_endpoints_;
  }
  // Outside the lock: a reader that fails to enable (DDS Security checks
  // permissions here) is deleted by its destructor, which takes the lock.
  if (enabled && reader->reader_->enable() != ReturnCode::RETCODE_OK)
    return make_error("cannot enable DDS reader on '" + topic + "'" + denial());
  return reader;
}

void DdsContext::delete_writer(fdds::DataWriter* w) {
  std::lock_guard<std::mutex> lock(mutex_);
  publisher_->delete_datawriter(w);
  --live_endpoints_;
}

void DdsContext::delete_reader(fdds::DataReader* r) {
  // Detach the listener first: delete_datareader then cannot race a callback
  // into a half-destroyed DdsReader.
  r->set_listener(nullptr);
  std::lock_guard<std::mutex> lock(mutex_);
  subscriber_->delete_datareader(r);
  --live_endpoints_;
}

}  // namespace earmag::dds
