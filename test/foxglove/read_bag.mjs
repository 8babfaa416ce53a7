// Read a shaper_ros MCAP file with Foxglove's own libraries and print JSON.
//
// @mcap/core opens the file (indexed when it has a summary, else streamed
// with every CRC checked, as Foxglove does for unindexed files);
// @foxglove/rosmsg parses the ros2msg schemas and
// @foxglove/rosmsg2-serialization decodes every CDR message.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { readFileSync } from "node:fs";
import zstd from "@foxglove/wasm-zstd";

await zstd.isLoaded;
const decompressHandlers = { zstd: (buf, size) => zstd.decompress(buf, Number(size)) };
const bytes = readFileSync(process.argv[2]);
const text = new TextDecoder();

const out = { profile: null, indexed: false, schemas: {}, channels: {},
  metadata: {}, counts: {}, force: [], positions: [], profile_layout: null,
  report_names: [] };
const decoders = new Map();
const channels = new Map();

function addChannel(channel, schema) {
  channels.set(channel.id, channel);
  out.channels[channel.topic] = { schema: schema.name,
    encoding: channel.messageEncoding,
    metadata: Object.fromEntries(channel.metadata) };
  out.schemas[schema.name] = text.decode(schema.data);
  decoders.set(channel.id,
    new MessageReader(parse(text.decode(schema.data), { ros2: true })));
}

function onMessage(m) {
  const topic = channels.get(m.channelId).topic;
  const msg = decoders.get(m.channelId).readMessage(m.data);
  out.counts[topic] = (out.counts[topic] ?? 0) + 1;
  if (topic === "/force")
    out.force.push([m.logTime.toString(), m.publishTime.toString(), msg.data]);
  if (topic === "/joint_states")
    out.positions.push(Array.from(msg.position));
  if (topic === "/shaper/profile")
    out.profile_layout = msg.layout.dim.map((d) => [d.label, d.size, d.stride]);
  if (topic === "/shaper/design_report") out.report_names.push(msg.name);
}

let indexed = null;
try {
  indexed = await McapIndexedReader.Initialize({ decompressHandlers,
    readable: { size: async () => BigInt(bytes.length),
      read: async (o, l) => bytes.subarray(Number(o), Number(o + l)) } });
} catch (e) {
  out.index_error = String(e.message ?? e);
}
if (indexed) {
  out.indexed = true;
  out.profile = indexed.header.profile;
  for (const [, c] of indexed.channelsById)
    addChannel(c, indexed.schemasById.get(c.schemaId));
  for (const mi of indexed.metadataIndexes) {
    for await (const rec of indexed.readMetadata({ name: mi.name }))
      out.metadata[rec.name] = Object.fromEntries(rec.metadata);
  }
  for await (const m of indexed.readMessages()) onMessage(m);
} else {
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(bytes);
  const schemas = new Map();
  let rec;
  while ((rec = stream.nextRecord())) {
    if (rec.type === "Header") out.profile = rec.profile;
    else if (rec.type === "Schema") schemas.set(rec.id, rec);
    else if (rec.type === "Channel") addChannel(rec, schemas.get(rec.schemaId));
    else if (rec.type === "Metadata") out.metadata[rec.name] = Object.fromEntries(rec.metadata);
    else if (rec.type === "Message") onMessage(rec);
  }
  out.stream_done = stream.done();
}
process.stdout.write(JSON.stringify(out));
