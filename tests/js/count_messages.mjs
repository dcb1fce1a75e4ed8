// Test-only: open MCAP files with Foxglove's indexed reader (@mcap/core McapIndexedReader, the
// reader the Foxglove app uses for files) and print, as one JSON line, per file the message
// count per topic and whether the log times come out in order. Usage: node count_messages.mjs FILE...
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";
import lz4 from "lz4js";

const decompressHandlers = {
  zstd: (data, size) => zstdDecompress(data, new Uint8Array(Number(size))),
  lz4: (data, size) => {
    return new Uint8Array(lz4.decompress(data, Number(size)));
  },
};

async function countFile(path) {
  const handle = await open(path, "r");
  try {
    const { size } = await handle.stat();
    const readable = {
      size: async () => BigInt(size),
      read: async (offset, length) => {
        const buffer = new Uint8Array(Number(length));
        await handle.read(buffer, 0, Number(length), Number(offset));
        return buffer;
      },
    };
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    const topics = {};
    let count = 0;
    let ordered = true;
    let last = -1n;
    for await (const message of reader.readMessages()) {
      const channel = reader.channelsById.get(message.channelId);
      topics[channel.topic] = (topics[channel.topic] ?? 0) + 1;
      if (message.logTime < last) ordered = false;
      last = message.logTime;
      count += 1;
    }
    return { path, ok: true, count, topics, ordered, chunks: reader.chunkIndexes.length };
  } catch (error) {
    return { path, ok: false, error: String(error) };
  } finally {
    await handle.close();
  }
}

const results = [];
for (const path of process.argv.slice(2)) results.push(await countFile(path));
console.log(JSON.stringify(results));
