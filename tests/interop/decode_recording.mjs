#!/usr/bin/env node
// Decodes an earmag recording the way Foxglove does, and prints what it sees as JSON.
//
// Why: an earmag recording promises that Foxglove (and any omgidl reader) can open it
// without earmag: every channel's schema is the type's IDL text (encoding "omgidl") and
// every message is the CDR bytes Fast DDS would put on the wire (encoding "cdr").
// earmag's own tests decode recordings with Fast CDR and the generated C++ classes, which
// cannot catch IDL text that only fastddsgen accepts, or CDR that only Fast CDR reads.
// This script uses Foxglove's own packages instead:
//   - @mcap/core McapIndexedReader: Footer, summary and chunk indexes, CRCs checked;
//   - @foxglove/omgidl-parser parseIDL: the schema text of each channel;
//   - @foxglove/omgidl-serialization MessageReader: each message, rooted at the Schema
//     record's name (Foxglove's MCAP support does the same for omgidl + cdr channels:
//     parseIDL(schema text), then new MessageReader(schema.name, definitions)).
// recording_npm_interop_test (tests/interop/) compares the output with what was written.
//
// Pinned versions (exact; `--pins` prints them, and the test installs those):
//   @mcap/core 2.2.2
//   @foxglove/omgidl-parser 1.1.0
//   @foxglove/omgidl-serialization 1.0.3
//   @foxglove/cdr 3.5.0   (the CDR reader underneath MessageReader: pinned as well,
//                          since it, not MessageReader, implements the alignment rules)
// The script refuses to run against other installed versions: it reaches one private
// method of MessageReader (see decodedSize) that is only known to exist in these.
//
// Usage:
//   node decode_recording.mjs FILE.mcap --prefix DIR   decode FILE with DIR/node_modules
//   node decode_recording.mjs --pins                   print "name@version" lines
//
// Output (stdout, one JSON object). 64-bit integers (int64/uint64, which MessageReader
// returns as BigInt) are decimal strings, so no value passes through a double; 32-bit
// integers, floats and booleans are JSON numbers/booleans; an enum member is its name,
// looked up in the enum's definition in the schema (as Foxglove displays it), or
// {"unknown_enum_value": N} when the schema has no member with that value.
//   { versions: {package: version},
//     statistics: {message_count, schema_count, channel_count, chunk_count,
//                  channel_message_counts: {channel_id: n}} | null,
//     schemas:  [{id, name, encoding, error?}],       error: parseIDL failed
//     channels: [{id, topic, schema_id, schema_name, schema_encoding, message_encoding,
//                 metadata}],
//     messages: [{channel_id, topic, sequence, log_time, publish_time, size,
//                 header_hex, consumed, value | error}] }     (log_time order)
// `consumed` is how many bytes of the message (header included) the decoder read.
// A message that does not decode gets `error` and the run goes on; the exit status is
// 0 whenever the file could be read, 1 when a reader throws, 2 on bad arguments.

import { createRequire } from "node:module";
import { existsSync, readFileSync } from "node:fs";
import { open } from "node:fs/promises";
import path from "node:path";

const PINNED = {
  "@mcap/core": "2.2.2",
  "@foxglove/omgidl-parser": "1.1.0",
  "@foxglove/omgidl-serialization": "1.0.3",
  "@foxglove/cdr": "3.5.0",
};

// CJS entry points: ESM imports would ignore the --prefix layout (no NODE_PATH).
function loader(prefix) {
  return createRequire(path.join(path.resolve(prefix), "package.json"));
}

// The version of the copy of `name` that `require` loads, found from its entry point
// (packages may not export their package.json).
function loadedVersion(require, name) {
  for (let dir = path.dirname(require.resolve(name)); dir !== path.dirname(dir); dir = path.dirname(dir)) {
    const file = path.join(dir, "package.json");
    if (!existsSync(file)) continue;
    const pkg = JSON.parse(readFileSync(file, "utf8"));
    if (pkg.name === name) return pkg.version;
  }
  throw new Error(`no package.json above ${require.resolve(name)}`);
}

// The @foxglove/cdr that matters is the one MessageReader loads, so it is looked up from
// there: a nested copy of another version would otherwise go unnoticed.
function checkVersions(require) {
  const fromSerialization = createRequire(require.resolve("@foxglove/omgidl-serialization"));
  const versions = {};
  for (const [name, want] of Object.entries(PINNED)) {
    const have = loadedVersion(name === "@foxglove/cdr" ? fromSerialization : require, name);
    if (have !== want) throw new Error(`${name} is ${have}, this script is pinned to ${want}`);
    versions[name] = have;
  }
  return versions;
}

const hex = (bytes) => Buffer.from(bytes.buffer, bytes.byteOffset, bytes.byteLength).toString("hex");

// The decoded value of one IDL type as JSON-safe data (see the header for the rules).
// Walks the definitions rather than the object, so a field MessageReader skipped is an
// error rather than silently absent.
class JsonView {
  constructor(definitions) {
    this.byName = new Map(definitions.map((d) => [d.name ?? "", d]));
  }

  struct(typeName, obj, where) {
    const def = this.byName.get(typeName);
    if (def === undefined || def.aggregatedKind !== "struct")
      throw new Error(`${where}: ${typeName} is not a struct of the schema`);
    if (obj === null || typeof obj !== "object") throw new Error(`${where}: not an object`);
    const out = {};
    for (const field of def.definitions) {
      if (field.isConstant === true) continue;
      if (!(field.name in obj)) throw new Error(`${where}.${field.name}: not decoded`);
      out[field.name] = this.field(field, obj[field.name], `${where}.${field.name}`);
    }
    return out;
  }

  field(field, value, where) {
    if (field.isArray === true) {
      if (!Array.isArray(value) && !ArrayBuffer.isView(value))
        throw new Error(`${where}: expected a sequence`);
      return Array.from(value, (v, i) => this.element(field, v, `${where}[${i}]`));
    }
    return this.element(field, value, where);
  }

  element(field, value, where) {
    if (field.isComplex === true) return this.struct(field.type, value, where);
    if (field.enumType !== undefined) return this.enumName(field.enumType, value, where);
    switch (field.type) {
      case "int64":
      case "uint64":
        if (typeof value !== "bigint") throw new Error(`${where}: ${field.type} not a BigInt`);
        return value.toString();
      case "bool":
        if (typeof value !== "boolean") throw new Error(`${where}: bool not a boolean`);
        return value;
      case "string":
        if (typeof value !== "string") throw new Error(`${where}: string not a string`);
        return value;
      default:
        if (typeof value !== "number") throw new Error(`${where}: ${field.type} not a number`);
        if (!Number.isFinite(value)) return { non_finite: String(value) };  // JSON has no NaN
        return value;
    }
  }

  // An enum is a module of constants in the parsed schema; its members are its values.
  enumName(enumType, value, where) {
    const def = this.byName.get(enumType);
    if (def === undefined) throw new Error(`${where}: enum ${enumType} not in the schema`);
    const member = def.definitions.find((d) => d.isConstant === true && d.value === value);
    return member ? member.name : { unknown_enum_value: value };
  }
}

// How many bytes MessageReader consumed: readMessage() does not say, so this repeats its
// three lines with our own CdrReader. Trailing bytes it never reached would mean the
// schema describes less than the writer wrote.
function decodedSize(cdr, reader, bytes) {
  if (typeof reader.readAggregatedType !== "function")
    throw new Error("MessageReader.readAggregatedType is gone: re-check decodedSize()");
  const r = new cdr.CdrReader(bytes);
  reader.readAggregatedType(reader.rootDefinition, r, {
    usesDelimiterHeader: r.usesDelimiterHeader,
    usesMemberHeader: r.usesMemberHeader,
  });
  return r.decodedBytes;
}

function decoderFor(schema, parser, serialization) {
  if (schema.encoding !== "omgidl") return { error: `schema encoding is ${schema.encoding}` };
  try {
    const definitions = parser.parseIDL(new TextDecoder().decode(schema.data));
    return {
      reader: new serialization.MessageReader(schema.name, definitions),
      view: new JsonView(definitions),
    };
  } catch (error) {
    return { error: `parseIDL/MessageReader: ${error?.message ?? error}` };
  }
}

async function decode(file, prefix) {
  const require = loader(prefix);
  const versions = checkVersions(require);
  const mcap = require("@mcap/core");
  const parser = require("@foxglove/omgidl-parser");
  const serialization = require("@foxglove/omgidl-serialization");
  const cdr = require("@foxglove/cdr");

  const handle = await open(file, "r");
  try {
    const readable = {
      size: async () => BigInt((await handle.stat()).size),
      read: async (offset, size) => {
        const buffer = new Uint8Array(Number(size));
        const { bytesRead } = await handle.read(buffer, 0, buffer.length, Number(offset));
        if (bytesRead !== buffer.length) throw new Error(`short read at ${offset}`);
        return buffer;
      },
    };
    const mcapReader = await mcap.McapIndexedReader.Initialize({ readable });

    const decoders = new Map();
    const schemas = [];
    for (const schema of [...mcapReader.schemasById.values()].sort((a, b) => a.id - b.id)) {
      const d = decoderFor(schema, parser, serialization);
      decoders.set(schema.id, d);
      schemas.push({ id: schema.id, name: schema.name, encoding: schema.encoding,
                     ...(d.error ? { error: d.error } : {}) });
    }
    const channels = [...mcapReader.channelsById.values()].sort((a, b) => a.id - b.id).map((c) => {
      const schema = mcapReader.schemasById.get(c.schemaId);
      return { id: c.id, topic: c.topic, schema_id: c.schemaId, schema_name: schema?.name ?? null,
               schema_encoding: schema?.encoding ?? null, message_encoding: c.messageEncoding,
               metadata: Object.fromEntries(c.metadata) };
    });

    const messages = [];
    for await (const m of mcapReader.readMessages({ validateCrcs: true })) {
      const channel = mcapReader.channelsById.get(m.channelId);
      const out = { channel_id: m.channelId, topic: channel?.topic ?? null, sequence: m.sequence,
                    log_time: m.logTime.toString(), publish_time: m.publishTime.toString(),
                    size: m.data.byteLength, header_hex: hex(m.data.subarray(0, 4)) };
      const d = channel ? decoders.get(channel.schemaId) : undefined;
      try {
        if (d === undefined) throw new Error("channel has no schema");
        if (d.error) throw new Error(d.error);
        if (channel.messageEncoding !== "cdr") throw new Error(`encoding ${channel.messageEncoding}`);
        const value = d.reader.readMessage(m.data);
        out.consumed = decodedSize(cdr, d.reader, m.data);
        out.value = d.view.struct(d.reader.rootDefinition.name, value, channel.topic);
      } catch (error) {
        out.error = String(error?.message ?? error);
      }
      messages.push(out);
    }

    const st = mcapReader.statistics;
    return {
      versions,
      statistics: st === undefined ? null : {
        message_count: st.messageCount.toString(),
        schema_count: st.schemaCount,
        channel_count: st.channelCount,
        chunk_count: st.chunkCount,
        channel_message_counts: Object.fromEntries(
          [...st.channelMessageCounts].map(([id, n]) => [id, n.toString()])),
      },
      schemas,
      channels,
      messages,
    };
  } finally {
    await handle.close();
  }
}

async function main(argv) {
  if (argv.length === 1 && argv[0] === "--pins") {
    for (const [name, version] of Object.entries(PINNED)) process.stdout.write(`${name}@${version}\n`);
    return 0;
  }
  if (argv.length !== 3 || argv[1] !== "--prefix") {
    process.stderr.write("usage: decode_recording.mjs FILE.mcap --prefix DIR | --pins\n");
    return 2;
  }
  const result = await decode(argv[0], argv[2]);
  process.stdout.write(JSON.stringify(result) + "\n");
  return 0;
}

// exitCode rather than exit(): the output can be megabytes, and must be flushed whole.
main(process.argv.slice(2)).then(
  (code) => {
    process.exitCode = code;
  },
  (error) => {
    process.stderr.write(`decode_recording: ${error?.stack ?? error}\n`);
    process.exitCode = 1;
  },
);
