// A Foxglove WebSocket client for the live view's tests: Foxglove's own client
// (@foxglove/ws-protocol) and decoders (@foxglove/rosmsg, @foxglove/rosmsg2-serialization).
// Prints one JSON line per event. Usage:
//   node client.mjs URL [--seconds S] [--topics a,b] [--stall] [--get] [--set NAME=JSON ...]
//                       [--wait-for NAME ...]
// --wait-for: ask for these parameters every 200 ms until the server has them all (their
// nodes discovered), then go on; --set: then, at once; --get: all the parameters, after the
// server answered every --set (or 2 s after connecting when there is none), and exit once
// it is answered.
// --stall: subscribe, then never read again (the socket paused): a viewer that stalls.
import protocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = protocol;
const { parse } = rosmsg;
const { MessageReader } = serialization;

const args = process.argv.slice(2);
const url = args[0];
const option = (name, fallback) => {
  const i = args.indexOf(name);
  return i < 0 ? fallback : args[i + 1];
};
const seconds = Number(option("--seconds", "5"));
const wanted = option("--topics", "");
const topics = wanted ? new Set(wanted.split(",")) : undefined;
const stall = args.includes("--stall");
const sets = args.flatMap((a, i) => (a === "--set" ? [args[i + 1]] : []));
const waits = args.flatMap((a, i) => (a === "--wait-for" ? [args[i + 1]] : []));
let unanswered = sets.length;
const say = (event) =>
  console.log(JSON.stringify(event, (_, v) => (typeof v === "bigint" ? v.toString() : v)));

// foxglove-sdk 0.30 serves "foxglove.sdk.v1", the same protocol under the name the app now uses.
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL, "foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const channels = new Map();
client.on("serverInfo", (info) => say({ event: "serverInfo", name: info.name,
                                         capabilities: info.capabilities }));
client.on("status", (s) => say({ event: "status", level: s.level, message: s.message }));
client.on("time", (t) => say({ event: "time", timestamp: t.timestamp }));
client.on("parameterValues", (p) => {
  if (p.id === "wait") {  // not printed: the test reads what --set and --get return
    const have = new Set(p.parameters.map((q) => q.name));
    if (waits.every((name) => have.has(name))) setAndGet();
    else setTimeout(() => client.getParameters(waits, "wait"), 200);
    return;
  }
  say({ event: "parameterValues", id: p.id, parameters: p.parameters });
  if (p.id === "get") { say({ event: "done" }); process.exit(0); }  // all it was asked
  if (p.id === "set" && --unanswered === 0 && args.includes("--get")) {
    client.getParameters([], "get");
  }
});
client.on("advertise", (list) => {
  for (const channel of list) {
    say({ event: "advertise", topic: channel.topic, encoding: channel.encoding,
          schemaName: channel.schemaName, schemaEncoding: channel.schemaEncoding });
    if (topics && !topics.has(channel.topic)) continue;
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    const id = client.subscribe(channel.id);
    channels.set(id, { topic: channel.topic, reader });
  }
  if (stall) ws._socket.pause();
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const { topic, reader } = channels.get(subscriptionId);
  say({ event: "message", topic, logTime: timestamp, message: reader.readMessage(data) });
});
const setAndGet = () => {
  say({ event: "ready" });
  for (const s of sets) {
    const eq = s.indexOf("=");
    client.setParameters([{ name: s.slice(0, eq), value: JSON.parse(s.slice(eq + 1)) }], "set");
  }
  // --get alone: every parameter of the graph, once its nodes had 2 s to be discovered
  if (!sets.length && args.includes("--get")) {
    setTimeout(() => client.getParameters([], "get"), 2000);
  }
};
client.on("open", () => {
  say({ event: "open" });
  if (waits.length) client.getParameters(waits, "wait");
  else setAndGet();
});
client.on("error", (e) => say({ event: "error", message: String(e && e.message) }));
setTimeout(() => { say({ event: "done" }); process.exit(0); }, seconds * 1000);
