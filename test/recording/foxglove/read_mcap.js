// Read an MCAP file with Foxglove's TypeScript library (@mcap/core, as Foxglove uses it):
// the indexed reader (summary, chunk indexes) and every message in log-time order.
// Prints JSON: profile, per-topic counts and schema names, and whether times are ordered.
"use strict";
const fs = require("fs");
const { McapIndexedReader } = require("@mcap/core");
const fzstd = require("fzstd");

async function main(path) {
  const handle = await fs.promises.open(path, "r");
  const size = (await handle.stat()).size;
  const readable = {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      await handle.read(buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: { zstd: (data, decompressedSize) => fzstd.decompress(data, new Uint8Array(Number(decompressedSize))) },
  });
  const counts = {};
  const schemas = {};
  let last = -1n;
  let ordered = true;
  for await (const message of reader.readMessages()) {
    const channel = reader.channelsById.get(message.channelId);
    counts[channel.topic] = (counts[channel.topic] || 0) + 1;
    schemas[channel.topic] = reader.schemasById.get(channel.schemaId).name;
    if (message.logTime < last) ordered = false;
    last = message.logTime;
  }
  await handle.close();
  console.log(JSON.stringify({ profile: reader.header.profile, counts, schemas, ordered,
    statistics: Number(reader.statistics.messageCount) }));
}

main(process.argv[2]).catch((error) => { console.error(String(error)); process.exit(1); });
