#include "recording/recording_writer.h"

#include "earmag_idl/idl_text.h"
#include "msgs/message_catalog.h"

#include <sstream>

namespace earmag::recording {
namespace {

std::string without_includes(const std::string& text) {
  std::istringstream in(text);
  std::ostringstream out;
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("#include", 0) != 0) out << line << "\n";
  return out.str();
}

const char* qos_name(msgs::QosClass q) {
  switch (q) {
    case msgs::QosClass::kSensor: return "sensor";
    case msgs::QosClass::kReliable: return "reliable";
    case msgs::QosClass::kDurable: return "durable";
  }
  return "?";
}

}  // namespace

Result<std::string> schema_text(const std::string& type_name) {
  const msgs::MessageType* t = msgs::find_type(type_name);
  if (t == nullptr) return make_error("unknown message type '" + type_name + "'");
  const char* common = idl::file_text("common");
  const char* own = idl::file_text(t->idl_file);
  if (common == nullptr || own == nullptr)
    return make_error("no IDL text compiled in for " + type_name);
  return without_includes(common) + "\n" + without_includes(own);
}

Result<RecordingWriter> RecordingWriter::open(const std::string& path, const std::string& library,
                                              const std::string& topic_namespace) {
  mcap::WriterOptions o;
  o.library = library;
  auto w = mcap::Writer::open(path, o);
  if (!w) return w.error();
  return RecordingWriter(std::move(*w), topic_namespace);
}

Status RecordingWriter::write(const std::string& topic, const std::string& type_name,
                              uint64_t log_time_ns, uint64_t publish_time_ns,
                              const std::vector<uint8_t>& cdr) {
  auto it = channels_.find(topic);
  if (it == channels_.end()) {
    auto sit = schemas_.find(type_name);
    if (sit == schemas_.end()) {
      auto text = schema_text(type_name);
      if (!text) return text.error();
      auto id = writer_.add_schema(type_name, "omgidl", *text);
      if (!id) return id.error();
      sit = schemas_.emplace(type_name, *id).first;
    }
    const msgs::MessageType* t = msgs::find_type(type_name);
    std::map<std::string, std::string> meta = {
        {"earmag.type", type_name},
        {"earmag.qos", qos_name(t->qos)},
        {"earmag.dds_topic", namespace_.empty() ? topic : namespace_ + "/" + topic}};
    auto ch = writer_.add_channel(sit->second, topic, "cdr", meta);
    if (!ch) return ch.error();
    it = channels_.emplace(topic, ChannelInfo{*ch, type_name}).first;
  } else if (it->second.type_name != type_name) {
    return make_error("topic '" + topic + "' carries " + it->second.type_name + ", not " + type_name);
  }
  ++per_topic_[topic];
  return writer_.write_message(it->second.id, it->second.sequence++, log_time_ns, publish_time_ns,
                               cdr.data(), cdr.size());
}

Status RecordingWriter::close() { return writer_.close(); }

}  // namespace earmag::recording
