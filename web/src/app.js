// The pilot page of affordance_ros's pilot_console: a three.js view of the camera cloud, the primitives and
// one affordance's belief (Fig. 6 colours, computed by the console), and the pilot's controls. It speaks the
// Foxglove WebSocket protocol through @foxglove/ws-protocol to the console that served it.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { FoxgloveClient } from "@foxglove/ws-protocol";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const state = {
  connected: false, affordance: null, beliefVersion: 0, beliefCount: 0, primitives: [], selection: null,
  summary: null, statuses: [], webgl: true, error: null,
};
window.pilot = state;

// --- a minimal protobuf reader (foxglove.PointCloud) ---------------------------------------------------------
function pbFields(u8) {
  const out = new Map();
  const dv = new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
  let i = 0;
  const varint = () => {
    let result = 0, mul = 1, b;
    do { b = u8[i++]; result += (b & 0x7f) * mul; mul *= 128; } while (b & 0x80);
    return result;
  };
  while (i < u8.length) {
    const key = varint(), num = Math.floor(key / 8), wire = key & 7;
    let v;
    if (wire === 0) v = varint();
    else if (wire === 1) { v = dv.getFloat64(i, true); i += 8; }
    else if (wire === 2) { const n = varint(); v = u8.subarray(i, i + n); i += n; }
    else if (wire === 5) { v = dv.getUint32(i, true); i += 4; }
    else throw new Error(`protobuf wire type ${wire}`);
    if (!out.has(num)) out.set(num, []);
    out.get(num).push(v);
  }
  return out;
}

const decoder = new TextDecoder();
function decodePointCloud(u8) {
  const f = pbFields(u8);
  const stride = (f.get(4) || [0])[0];
  const fields = {};
  for (const raw of f.get(5) || []) {
    const pf = pbFields(raw);
    fields[decoder.decode(pf.get(1)[0])] = { offset: (pf.get(2) || [0])[0], type: (pf.get(3) || [0])[0] };
  }
  let data = (f.get(6) || [new Uint8Array(0)])[0];
  if (data.byteOffset % 8) data = data.slice();        // an aligned copy: typed views need aligned offsets
  const count = stride ? Math.floor(data.length / stride) : 0;
  const dv = new DataView(data.buffer, data.byteOffset, data.byteLength);
  const typed = { 1: [Uint8Array, 1], 6: [Int32Array, 4], 7: [Float32Array, 4], 8: [Float64Array, 8] };
  // column(name): the field of every point as one typed array (a strided view's copy; no per-value calls)
  const columns = new Map();
  const column = (name) => {
    if (!columns.has(name)) columns.set(name, readColumn(name));
    return columns.get(name);
  };
  const readColumn = (name) => {
    const fd = fields[name];
    const [T, size] = typed[fd.type] || [];
    if (!T) throw new Error(`numeric type ${fd.type}`);
    const out = new T(count);
    if (stride % size === 0 && fd.offset % size === 0) {
      const all = new T(data.buffer, data.byteOffset, Math.floor(data.byteLength / size));
      const step = stride / size, o = fd.offset / size;
      for (let i = 0; i < count; i++) out[i] = all[i * step + o];
    } else {
      for (let i = 0; i < count; i++) out[i] = get(name, i);
    }
    return out;
  };
  const get = (name, i) => {
    const fd = fields[name];
    const o = i * stride + fd.offset;
    switch (fd.type) {
      case 1: return dv.getUint8(o);
      case 6: return dv.getInt32(o, true);
      case 7: return dv.getFloat32(o, true);
      case 8: return dv.getFloat64(o, true);
      default: throw new Error(`numeric type ${fd.type}`);
    }
  };
  return { count, fields, get, column };
}

// --- the 3D view ----------------------------------------------------------------------------------------------
const view = $("view");
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d1f21);
const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 200);
camera.up.set(0, 0, 1);
camera.position.set(-1.5, -3.0, 3.0);
let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  view.appendChild(renderer.domElement);
} catch (err) {
  state.webgl = false;
  view.textContent = "WebGL is not available: the view is off, the controls still work.";
}
const controls = new OrbitControls(camera, renderer ? renderer.domElement : view);
controls.target.set(1.0, 0.5, 0.8);
scene.add(new THREE.AmbientLight(0xffffff, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(2, -3, 5);
scene.add(sun);
scene.add(new THREE.AxesHelper(0.3));

function resize() {
  const w = view.clientWidth || 800, h = view.clientHeight || 600;
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  if (renderer) renderer.setSize(w, h);
}
window.addEventListener("resize", resize);
resize();

let dirty = true;
controls.addEventListener("change", () => { dirty = true; });
function frame() {
  if (dirty && renderer) { renderer.render(scene, camera); dirty = false; state.frames = (state.frames || 0) + 1; }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

const cameraPoints = new THREE.Points(new THREE.BufferGeometry(), new THREE.PointsMaterial({ size: 0.004, color: 0x8a8a8a, transparent: true, opacity: 0.5 }));
scene.add(cameraPoints);
const beliefPoints = new THREE.Points(new THREE.BufferGeometry(),
  new THREE.PointsMaterial({ size: 0.025, vertexColors: true }));
beliefPoints.userData.pickable = "pose";
scene.add(beliefPoints);
const primitiveGroup = new THREE.Group();
scene.add(primitiveGroup);
const marker = new THREE.Mesh(new THREE.SphereGeometry(0.03, 16, 12),
  new THREE.MeshBasicMaterial({ color: 0xffffff, wireframe: true, depthTest: false }));
marker.visible = false;
scene.add(marker);
let belief = null;          // the decoded cloud of the chosen affordance

// One drawn point per position: a belief grid has several orientations at each position (16 on the
// sampled grids, consecutive), drawn on top of each other. The page draws the one with the highest belief
// (ties: the first); drawnPose maps a drawn point back to its pose, so a click selects that pose.
let drawnPose = new Int32Array(0);
function representatives(cloud) {
  const n = cloud.count;
  if (!n || !cloud.column || !cloud.fields.belief) return null;
  const x = cloud.column("x"), y = cloud.column("y"), z = cloud.column("z"), b = cloud.column("belief");
  const out = new Int32Array(n);
  let m = 0, best = 0;
  let start = 0;                // first pose of the current run of equal positions
  for (let i = 1; i <= n; i++) {
    if (i < n && x[i] === x[start] && y[i] === y[start] && z[i] === z[start]) {
      if (b[i] > b[best]) best = i;
      continue;
    }
    out[m++] = best;
    best = start = i;
  }
  return out.subarray(0, m);
}

function setCloud(points, cloud, withColor) {
  const rep = withColor && params.get("draw") !== "all" ? representatives(cloud) : null;
  const n = rep ? rep.length : cloud.count;
  const pos = new Float32Array(3 * n);
  const col = withColor ? new Float32Array(3 * n) : null;
  if (cloud.column && n) {
    const x = cloud.column("x"), y = cloud.column("y"), z = cloud.column("z");
    const [r, g, b] = col ? [cloud.column("red"), cloud.column("green"), cloud.column("blue")] : [];
    for (let k = 0; k < n; k++) {
      const i = rep ? rep[k] : k;
      pos[3 * k] = x[i]; pos[3 * k + 1] = y[i]; pos[3 * k + 2] = z[i];
      if (col) { col[3 * k] = r[i] / 255; col[3 * k + 1] = g[i] / 255; col[3 * k + 2] = b[i] / 255; }
    }
  }
  if (withColor) drawnPose = rep || Int32Array.from({ length: n }, (_, i) => i);
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(pos, 3));
  if (col) g.setAttribute("color", new THREE.BufferAttribute(col, 3));
  g.computeBoundingSphere();
  points.geometry.dispose();
  points.geometry = g;
  dirty = true;
}

function setPrimitives(list) {
  for (const c of [...primitiveGroup.children]) { primitiveGroup.remove(c); c.geometry.dispose(); }
  const colors = { plane: 0x338cff, cylinder: 0xff8c1a, sphere: 0x4dd94d };
  for (const p of list) {
    let geom, mesh;
    const mat = new THREE.MeshStandardMaterial({ color: colors[p.kind], transparent: true, opacity: 0.15,
      side: THREE.DoubleSide, depthWrite: false });
    if (p.kind === "plane") {
      const v = [];
      for (let k = 1; k + 1 < p.polygon.length; k++) v.push(...p.polygon[0], ...p.polygon[k], ...p.polygon[k + 1]);
      geom = new THREE.BufferGeometry();
      geom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(v), 3));
      geom.computeVertexNormals();
      mesh = new THREE.Mesh(geom, mat);
    } else if (p.kind === "cylinder") {
      geom = new THREE.CylinderGeometry(p.radius, p.radius, p.height, 24);
      mesh = new THREE.Mesh(geom, mat);
      mesh.position.set(...p.center);
      mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), new THREE.Vector3(...p.axis).normalize());
    } else {
      geom = new THREE.SphereGeometry(p.radius, 24, 16);
      mesh = new THREE.Mesh(geom, mat);
      mesh.position.set(...p.center);
    }
    mesh.userData.primitive = p;
    primitiveGroup.add(mesh);
  }
  state.primitives = list;
  dirty = true;
}

// --- picking ----------------------------------------------------------------------------------------------------
const raycaster = new THREE.Raycaster();
raycaster.params.Points.threshold = 0.02;
function pick(clientX, clientY) {
  const rect = (renderer ? renderer.domElement : view).getBoundingClientRect();
  const ndc = new THREE.Vector2(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const hits = raycaster.intersectObjects([beliefPoints, ...primitiveGroup.children], false);
  const poseHit = hits.find((h) => h.object === beliefPoints);
  if (poseHit && belief && poseHit.index < drawnPose.length) select({ type: "pose", index: drawnPose[poseHit.index] });
  else if (hits.length) select({ type: "primitive", id: hits[0].object.userData.primitive.id });
}

function poseOf(i) {
  const g = (n) => belief.get(n, i);
  return { position: { x: g("x"), y: g("y"), z: g("z") }, orientation: { x: g("qx"), y: g("qy"), z: g("qz"), w: g("qw") },
    masses: [g("belief"), g("disbelief"), g("uncertainty")], primitive: g("primitive_id") };
}

function select(sel) {
  state.selection = sel;
  if (sel.type === "pose") {
    const p = poseOf(sel.index);
    sel.pose = p;
    marker.position.set(p.position.x, p.position.y, p.position.z);
    $("selection").textContent = `pose ${sel.index} on primitive ${p.primitive}: (${p.position.x.toFixed(3)}, ` +
      `${p.position.y.toFixed(3)}, ${p.position.z.toFixed(3)}); b ${p.masses[0].toFixed(2)} d ${p.masses[1].toFixed(2)} ` +
      `u ${p.masses[2].toFixed(2)}`;
  } else {
    const p = state.primitives.find((q) => q.id === sel.id);
    const c = p.kind === "plane" ? p.polygon[0] : p.center;
    marker.position.set(...c);
    $("selection").textContent = `primitive ${p.kind} ${p.id}`;
  }
  marker.visible = true;
  $("validate").disabled = sel.type !== "pose";
  $("aplus").disabled = $("aminus").disabled = false;
  dirty = true;
}

let down = null;
view.addEventListener("pointerdown", (e) => { down = [e.clientX, e.clientY]; });
view.addEventListener("pointerup", (e) => {
  if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 5) pick(e.clientX, e.clientY);
  down = null;
});

// For tests and scripts: where a pose or a primitive is on the page.
function toScreen(v) {
  const rect = (renderer ? renderer.domElement : view).getBoundingClientRect();
  const p = v.clone().project(camera);
  return { x: rect.left + (p.x + 1) / 2 * rect.width, y: rect.top + (1 - p.y) / 2 * rect.height };
}
state.screenOfPose = (i) => toScreen(new THREE.Vector3(belief.get("x", i), belief.get("y", i), belief.get("z", i)));
state.poseOf = (i) => poseOf(i);
state.cameraCount = () => cameraPoints.geometry.getAttribute("position")?.count || 0;
state.frameBelief = (scale = 1.4) => {      // look at the whole belief cloud from the front left, above
  const s = beliefPoints.geometry.boundingSphere;
  if (!s) return;
  state.lookAt(s.center.x, s.center.y, s.center.z, scale * s.radius);
};
state.lookAt = (x, y, z, dist) => {
  controls.target.set(x, y, z);
  camera.position.set(x - 0.4 * dist, y - 0.8 * dist, z + 0.6 * dist);
  controls.update();
  dirty = true;
};

// --- the connection -----------------------------------------------------------------------------------------
const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/${location.search}`;
const client = new FoxgloveClient({ ws: new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
const channels = new Map();    // topic -> channel
const subs = new Map();        // subscription id -> topic
const bySubTopic = new Map();  // topic -> subscription id
const outgoing = new Map();    // topic -> client channel id

function subscribe(topic) {
  const ch = channels.get(topic);
  if (!ch || bySubTopic.has(topic)) return;
  const id = client.subscribe(ch.id);
  subs.set(id, topic);
  bySubTopic.set(topic, id);
}
function unsubscribe(topic) {
  const id = bySubTopic.get(topic);
  if (id === undefined) return;
  client.unsubscribe(id);
  subs.delete(id);
  bySubTopic.delete(topic);
}
const encoder = new TextEncoder();
function publish(topic, schemaName, obj) {
  if (!outgoing.has(topic)) outgoing.set(topic, client.advertise({ topic, encoding: "json", schemaName }));
  client.sendMessage(outgoing.get(topic), encoder.encode(JSON.stringify(obj)));
}

function chooseAffordance(name) {
  if (state.affordance) unsubscribe(`/affordances/${state.affordance}/belief`);
  state.affordance = name;
  belief = null;
  state.beliefCount = 0;
  setCloud(beliefPoints, { count: 0, get: () => 0 }, true);
  subscribe(`/affordances/${name}/belief`);
  renderSummary();
}

client.on("open", () => { state.connected = true; $("connection").textContent = `connected to ${location.host}`; });
client.on("close", () => { state.connected = false; $("connection").textContent = "disconnected"; });
client.on("error", (err) => { state.error = String(err); });
client.on("advertise", (list) => {
  for (const ch of list) channels.set(ch.topic, ch);
  const names = [...channels.keys()].map((t) => /^\/affordances\/(.+)\/belief$/.exec(t)).filter(Boolean).map((m) => m[1]);
  const sel = $("affordance");
  sel.innerHTML = "";
  for (const n of names) sel.add(new Option(n, n, false, n === state.affordance));
  for (const t of ["/camera/points", "/pilot/primitives", "/pilot/summary"]) subscribe(t);
  if (!state.affordance && names.length) {
    const wanted = params.get("affordance");
    chooseAffordance(names.includes(wanted) ? wanted : names[0]);
    sel.value = state.affordance;
  }
});
$("affordance").addEventListener("change", (e) => chooseAffordance(e.target.value));

client.on("message", ({ subscriptionId, data }) => {
  const topic = subs.get(subscriptionId);
  const u8 = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  if (topic === "/camera/points") setCloud(cameraPoints, decodePointCloud(u8), false);
  else if (topic === "/pilot/primitives") setPrimitives(JSON.parse(decoder.decode(u8)).primitives);
  else if (topic === "/pilot/summary") { state.summary = JSON.parse(decoder.decode(u8)); renderSummary(); }
  else if (topic === `/affordances/${state.affordance}/belief`) {
    belief = decodePointCloud(u8);
    setCloud(beliefPoints, belief, true);
    state.beliefCount = belief.count;
    state.beliefDrawn = drawnPose.length;     // points drawn: one per position
    state.beliefVersion += 1;
    state.beliefWallMs = Date.now();   // decoded and in the scene; drawn after the next frame:
    requestAnimationFrame(() => requestAnimationFrame(() => { state.beliefDrawnMs = Date.now(); }));
    if (state.selection && state.selection.type === "pose" && state.selection.index < belief.count) select(state.selection);
  }
});
client.on("status", (msg) => {
  state.statuses.push(msg);
  const el = $("message");
  el.textContent = msg.message;
  el.className = msg.level === 0 ? "info" : "warning";
});

function renderSummary() {
  const s = state.summary;
  if (!s) return;
  $("state").textContent = `robot: ${s.state}${s.executor && s.executor.paused === "True" ? " (paused)" : ""}`;
  $("outcome").textContent = `last outcome: ${s.last_outcome || "–"}`;
  const total = Object.values(s.observations || {}).reduce((a, b) => a + b, 0);
  $("observations").textContent = `observations: ${total} (pilot: ${s.pilot_observations})`;
  const body = $("uncertainty").querySelector("tbody");
  body.innerHTML = "";
  const u = (s.uncertainty || {})[state.affordance] || {};
  for (const [pid, v] of Object.entries(u).sort((a, b) => b[1] - a[1]).slice(0, 12)) {   // the 12 most uncertain
    const tr = body.insertRow();
    tr.insertCell().textContent = pid;
    tr.insertCell().textContent = v.toFixed(3);
  }
}

// --- controls -------------------------------------------------------------------------------------------------
for (const command of ["trigger", "pause", "resume", "stop"]) {
  $(command).addEventListener("click", () => publish("/pilot/executor", "affordance_ros/ExecutorCommand", { command }));
}
$("validate").addEventListener("click", () => {
  const sel = state.selection;
  if (!sel || sel.type !== "pose") return;
  publish(`/affordances/${state.affordance}/validate`, "geometry_msgs/msg/PoseStamped",
    { header: { frame_id: "world" }, pose: { position: sel.pose.position, orientation: sel.pose.orientation } });
});
function evidence(kind) {
  const sel = state.selection;
  if (!sel) return;
  const msg = { evidence: kind, eta: Number($("eta").value) };
  if (sel.type === "pose") msg.pose = { position: sel.pose.position, orientation: sel.pose.orientation };
  else msg.primitive_id = sel.id;
  publish(`/affordances/${state.affordance}/observation`, "affordance_ros/PilotEvidence", msg);
}
$("aplus").addEventListener("click", () => evidence("a+"));
$("aminus").addEventListener("click", () => evidence("a-"));
