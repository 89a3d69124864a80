#!/usr/bin/env node
// Independent check of an MCAP file with the reference TypeScript implementation.
//
// Why: earmag writes MCAP from the specification, without the reference libraries.
// This script opens a file with @mcap/core, the library Foxglove and the mcap tools
// are built on, through both of its readers, and prints what they see as JSON, so a
// test (mcap_npm_interop_test) can compare it with what earmag wrote:
//   - McapIndexedReader: reads the Footer, the summary (with its CRC) and the chunk
//     indexes, then the messages through the MessageIndex records (log_time order).
//   - McapStreamReader: reads every record from the start in file order, checking
//     chunk CRCs and the closing magic.
//
// Usage:
//   node check_mcap_summary.mjs FILE.mcap [--prefix DIR]
// DIR is where `npm install --prefix DIR @mcap/core` put node_modules; without it the
// package is looked up next to this script, as Node normally would.
//
// Output (stdout, one JSON object), 64-bit values as decimal strings:
//   { "indexed": View, "stream": View }
//   View = { schemas: [{id, name, encoding, data_hex}], channels: [{id, schema_id,
//            topic, message_encoding, metadata}], message_counts: {channel_id: n},
//            messages: [Msg], statistics (indexed only) }
//   Msg  = { channel_id, sequence, log_time, publish_time, data_hex }
// Exit status: 0 on success, 1 when a reader throws (the message goes to stderr),
// 2 on bad arguments.
//
// Extending: each message is turned into JSON by messageJson(), which is given the
// message's channel and schema; to add decoded payloads (e.g. CDR through
// @foxglove/omgidl-serialization), load the decoder with loadPackage() and add a field
// there.

import { createRequire } from "node:module";
import { open, readFile } from "node:fs/promises";
import path from "node:path";

function parseArgs(argv) {
  const args = { file: undefined, prefix: undefined };
  for (let i = 0; i < argv.length; i++) {
    if (argv[i] === "--prefix") {
      args.prefix = argv[++i];
    } else if (args.file === undefined) {
      args.file = argv[i];
    } else {
      return undefined;
    }
  }
  return args.file === undefined ? undefined : args;
}

// Loads an npm package from DIR/node_modules (or normally, without --prefix). The CJS
// entry point is used because ESM imports ignore NODE_PATH and --prefix layouts.
function loadPackage(name, prefix) {
  const base = prefix ? path.join(path.resolve(prefix), "package.json") : import.meta.url;
  return createRequire(base)(name);
}

const hex = (bytes) => Buffer.from(bytes.buffer, bytes.byteOffset, bytes.byteLength).toString("hex");

function schemaJson(schema) {
  return { id: schema.id, name: schema.name, encoding: schema.encoding, data_hex: hex(schema.data) };
}

function channelJson(channel) {
  return {
    id: channel.id,
    schema_id: channel.schemaId,
    topic: channel.topic,
    message_encoding: channel.messageEncoding,
    metadata: Object.fromEntries(channel.metadata),
  };
}

function messageJson(message, channel, schema) {
  return {
    channel_id: message.channelId,
    sequence: message.sequence,
    log_time: message.logTime.toString(),
    publish_time: message.publishTime.toString(),
    data_hex: hex(message.data),
  };
}

function statisticsJson(stats) {
  if (stats === undefined) return null;
  return {
    message_count: stats.messageCount.toString(),
    schema_count: stats.schemaCount,
    channel_count: stats.channelCount,
    chunk_count: stats.chunkCount,
    attachment_count: stats.attachmentCount,
    metadata_count: stats.metadataCount,
    message_start_time: stats.messageStartTime.toString(),
    message_end_time: stats.messageEndTime.toString(),
    channel_message_counts: Object.fromEntries(
      [...stats.channelMessageCounts].map(([id, n]) => [id, n.toString()]),
    ),
  };
}

// Builds a View from Schema/Channel records and messages in the order given.
function view(schemasById, channelsById, messages) {
  const counts = {};
  const out = [];
  for (const m of messages) {
    counts[m.channelId] = (counts[m.channelId] ?? 0) + 1;
    const channel = channelsById.get(m.channelId);
    out.push(messageJson(m, channel, channel ? schemasById.get(channel.schemaId) : undefined));
  }
  return {
    schemas: [...schemasById.values()].sort((a, b) => a.id - b.id).map(schemaJson),
    channels: [...channelsById.values()].sort((a, b) => a.id - b.id).map(channelJson),
    message_counts: counts,
    messages: out,
  };
}

async function readIndexed(mcap, file) {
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
    const reader = await mcap.McapIndexedReader.Initialize({ readable });
    const messages = [];
    for await (const m of reader.readMessages({ validateCrcs: true })) messages.push(m);
    return {
      ...view(reader.schemasById, reader.channelsById, messages),
      statistics: statisticsJson(reader.statistics),
      chunk_count: reader.chunkIndexes.length,
    };
  } finally {
    await handle.close();
  }
}

async function readStream(mcap, file) {
  const reader = new mcap.McapStreamReader({ validateCrcs: true });
  reader.append(new Uint8Array(await readFile(file)));
  const schemas = new Map();
  const channels = new Map();
  const messages = [];
  for (let record; (record = reader.nextRecord()); ) {
    if (record.type === "Schema") schemas.set(record.id, record);
    else if (record.type === "Channel") channels.set(record.id, record);
    else if (record.type === "Message") messages.push(record);
  }
  if (!reader.done()) throw new Error("stream reader did not reach the Footer and closing magic");
  return view(schemas, channels, messages);
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  if (!args) {
    process.stderr.write("usage: check_mcap_summary.mjs FILE.mcap [--prefix DIR]\n");
    return 2;
  }
  const mcap = loadPackage("@mcap/core", args.prefix);
  const result = {
    indexed: await readIndexed(mcap, args.file),
    stream: await readStream(mcap, args.file),
  };
  process.stdout.write(JSON.stringify(result, null, 1) + "\n");
  return 0;
}

main().then(
  (code) => process.exit(code),
  (error) => {
    process.stderr.write(`check_mcap_summary: ${error?.stack ?? error}\n`);
    process.exit(1);
  },
);
