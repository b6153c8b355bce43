// skelfix live viewer: three.js scene at real scale (metres, floor at y = 0), raw and cleaned
// skeletons from /ws, drawn at the display's rate with render-time prediction; WebXR "Enter VR".
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { VRButton } from 'three/addons/webxr/VRButton.js';

// Colours by provenance name; the codes, like the whole frame layout, come from the server's
// config (wire schema), never from a copy here.
const COLOUR_BY_PROVENANCE = { tracked: 0xffffff, untracked: 0x111111, fitted: 0x2f6cff,
  estimated: 0xff2a2a, predicted: 0xf0c000, swapped: 0xc060ff };
let wire = null;      // config.wire: offsets, units, sentinels, bit fields, codes
let colourByCode = [];
const RAW_COLOUR = 0x8a8f96;
const MAX_PREDICT_S = 0.1;
const MAX_LATENCY_S = 0.25;  // the most camera latency the calibration searches
const stats = { framesIn: 0, framesDrawn: 0, bodies: 0, lastSeq: 0, bytes: 0 };
window.skelfixStats = stats;

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.xr.enabled = true;
renderer.xr.setReferenceSpaceType('local-floor');  // our floor (y = 0) at the headset's floor
document.body.appendChild(renderer.domElement);
document.body.appendChild(VRButton.createButton(renderer));

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2a2f36);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 1.2);
sun.position.set(2, 4, 1);
scene.add(sun);

// Everything of the room frame hangs here: in an XR session, once the server's headset
// calibration is locked, this group is the room in the headset's space (its matrix), so the
// wearer sees their body around them and a spectator sees the person where they stand.
const world = new THREE.Group();
world.matrixAutoUpdate = false;
scene.add(world);
let calibration = null;  // the server's: {state, matrix, rms_m, latency_ms, wearer, ...}
let headJoint = -1;
window.skelfixXR = { frames: 0, twoEyes: 0, predicted: 0, posesSent: 0, calibrated: 0,
  last: null, resets: 0 };

const view = new THREE.PerspectiveCamera(55, window.innerWidth / window.innerHeight, 0.05, 50);
view.position.set(1.7, 1.7, 0.2);
const controls = new OrbitControls(view, renderer.domElement);
controls.target.set(0, 1.0, 2.5);
controls.update();

// The room's analogue: floor grid, a simple default room, the camera and its field of view.
const floor = new THREE.Mesh(new THREE.PlaneGeometry(8, 8),
  new THREE.MeshStandardMaterial({ color: 0x3b4149, roughness: 0.9 }));
floor.rotation.x = -Math.PI / 2;
floor.position.set(0, 0, 2.5);
world.add(floor);
const grid = new THREE.GridHelper(8, 16, 0x6a7380, 0x4a525c);
grid.position.set(0, 0.002, 2.5);
world.add(grid);
const defaultRoom = new THREE.Group();
const wallMat = new THREE.MeshStandardMaterial({ color: 0x59616b, side: THREE.BackSide,
  transparent: true, opacity: 0.35 });
const walls = new THREE.Mesh(new THREE.BoxGeometry(8, 2.8, 8), wallMat);
walls.position.set(0, 1.4, 2.5);
defaultRoom.add(walls);
world.add(defaultRoom);
const kinect = new THREE.Group();
const sensor = new THREE.Mesh(new THREE.BoxGeometry(0.25, 0.07, 0.07),
  new THREE.MeshStandardMaterial({ color: 0x111111 }));
kinect.add(sensor);
const fovCam = new THREE.PerspectiveCamera(60, 70.6 / 60, 0.5, 4.5);
const fovHelper = new THREE.CameraHelper(fovCam);
kinect.add(fovCam);
world.add(kinect);
scene.add(fovHelper);  // it follows fovCam's world matrix, the world group's included

function placeCamera(cam) {
  kinect.position.set(0, cam.height_m, 0);
  // The room frame has the camera looking along +Z; three.js cameras look along -Z.
  kinect.rotation.set(0, 0, 0);
  fovCam.rotation.set(0, Math.PI, 0);
  fovCam.fov = cam.fov_deg[1];
  fovCam.aspect = cam.fov_deg[0] / cam.fov_deg[1];
  fovCam.updateProjectionMatrix();
  fovHelper.update();
}

async function loadRoom(url) {
  if (!url) return;
  try {
    if (url.endsWith('.ply')) {
      const { PLYLoader } = await import('three/addons/loaders/PLYLoader.js');
      const geom = await new PLYLoader().loadAsync(url);
      const mat = geom.hasAttribute('color')
        ? new THREE.PointsMaterial({ size: 0.01, vertexColors: true })
        : new THREE.PointsMaterial({ size: 0.01, color: 0xbbbbbb });
      const cloud = geom.index ? new THREE.Mesh(geom, new THREE.MeshStandardMaterial({ color: 0xaaaaaa }))
        : new THREE.Points(geom, mat);
      world.add(cloud);
    } else {
      const { GLTFLoader } = await import('three/addons/loaders/GLTFLoader.js');
      const gltf = await new GLTFLoader().loadAsync(url);
      world.add(gltf.scene);
    }
    defaultRoom.visible = false;
  } catch (err) {
    console.error('room file could not be loaded', err);
  }
}

// Skeletons: one per body, cleaned (coloured by provenance) and raw (grey).
const jointGeom = new THREE.SphereGeometry(0.025, 12, 8);
const rawGeom = new THREE.SphereGeometry(0.015, 8, 6);
let bones = [];
const skeletons = new Map();

function makeSkeleton(nJoints) {
  const group = new THREE.Group();
  const joints = [];
  const rawJoints = [];
  for (let j = 0; j < nJoints; j++) {
    const m = new THREE.Mesh(jointGeom, new THREE.MeshStandardMaterial({ color: 0xffffff }));
    group.add(m);
    joints.push(m);
    const r = new THREE.Mesh(rawGeom, new THREE.MeshBasicMaterial({ color: RAW_COLOUR,
      transparent: true, opacity: 0.7 }));
    group.add(r);
    rawJoints.push(r);
  }
  const lineGeom = new THREE.BufferGeometry();
  lineGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bones.length * 6), 3));
  const lines = new THREE.LineSegments(lineGeom, new THREE.LineBasicMaterial({ color: 0xdddddd }));
  const rawLineGeom = new THREE.BufferGeometry();
  rawLineGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bones.length * 6), 3));
  const rawLines = new THREE.LineSegments(rawLineGeom, new THREE.LineBasicMaterial({
    color: RAW_COLOUR, transparent: true, opacity: 0.6 }));
  group.add(lines);
  group.add(rawLines);
  world.add(group);
  return { group, joints, rawJoints, lines, rawLines, prev: null, cur: null, seen: 0 };
}

function useWire(schema) {
  wire = schema;
  colourByCode = [];
  for (const [name, code] of Object.entries(schema.provenance)) {
    colourByCode[code] = COLOUR_BY_PROVENANCE[name] ?? 0xffffff;
  }
}

// A joint's colour: its provenance, or (no method ran) tracked / untracked from its state.
function jointColour(packed) {
  const pk = wire.packed;
  const prov = (packed >> pk.provenance_bits[0]) & ((1 << pk.provenance_bits[1]) - 1);
  if (prov !== wire.provenance.none) return colourByCode[prov];
  const state = (packed >> pk.state_bits[0]) & ((1 << pk.state_bits[1]) - 1);
  return state === wire.state.tracked ? COLOUR_BY_PROVENANCE.tracked : COLOUR_BY_PROVENANCE.untracked;
}

function decode(buf) {
  if (!wire) return null;
  const dv = new DataView(buf);
  const h = wire.header, bd = wire.body;
  if (dv.getUint8(0) !== wire.magic || dv.getUint8(1) !== wire.version
      || dv.getUint8(h.kind) !== wire.kind_frame) return null;
  const n = dv.getUint8(h.bodies);
  const t = dv.getFloat64(h.t, true);
  const seq = dv.getUint32(h.seq, true);
  const unit = wire.position_unit_m, rawUnit = wire.raw_offset_unit_m;
  let off = h.size;
  const bodies = [];
  for (let b = 0; b < n; b++) {
    const number = dv.getUint32(off + bd.number, true);
    const J = dv.getUint8(off + bd.joints);
    const flags = dv.getUint8(off + bd.flags);
    const model = dv.getUint8(off + bd.model);
    off += bd.size;
    const cleaned = new Float32Array(J * 3);
    const cleanOk = new Uint8Array(J);
    for (let k = 0; k < J * 3; k++) {
      const v = dv.getInt16(off + 2 * k, true);
      cleaned[k] = v * unit;
      if (v === wire.no_position) cleanOk[Math.floor(k / 3)] = 2;
    }
    off += 6 * J;
    let velocity = null;
    if (flags & bd.flag_motion) {
      velocity = new Float32Array(J * 3);
      for (let k = 0; k < J * 3; k++) velocity[k] = dv.getInt8(off + k) * wire.velocity_unit_m_s;
      off += 3 * J;
    }
    let raw = null, packed = null;
    if (flags & bd.flag_detail) {
      raw = new Float32Array(J * 3);
      for (let k = 0; k < J * 3; k++) raw[k] = cleaned[k] + dv.getInt8(off + k) * rawUnit;
      off += 3 * J;
      packed = new Uint8Array(buf, off, J).slice();
      off += J;
    }
    bodies.push({ number, J, cleaned, cleanOk, model, velocity, raw, packed });
  }
  return { t, seq, bodies };
}

// The stream's clock against ours: the frame that arrived soonest after it was made sets the
// offset (a min-delay estimate); it decays slowly so that it follows drift.
const clock = { offset: null };
function observeClock(t, now) {
  const sample = t - now;
  if (clock.offset === null || sample > clock.offset) clock.offset = sample;
  else clock.offset += (sample - clock.offset) * 0.002;
}

// The method's own prediction dt seconds after a frame (the wire's motion models).
let parents = [], order = [];
function useBones(list, nJoints) {
  parents = new Array(nJoints).fill(-1);
  const kids = Array.from({ length: nJoints }, () => []);
  for (const [p, c] of list) { parents[c] = p; kids[p].push(c); }
  order = [];
  const todo = parents.map((p, j) => (p < 0 ? j : -1)).filter((j) => j >= 0);
  while (todo.length) { const j = todo.shift(); order.push(j); todo.push(...kids[j]); }
}

// Each bone's length for the bone-vector model, smoothed across frames: positions arrive in
// whole millimetres, so a raw |child − parent| wobbles by up to ±0.9 mm from frame to frame;
// a real change of length (more than 5 mm: a method still learning it) is taken at once.
function trackLengths(sk, cur) {
  const len = sk.len || (sk.len = new Float32Array(cur.J).fill(NaN));
  for (const j of order) {
    const p = parents[j];
    if (p < 0 || cur.cleanOk[j] || cur.cleanOk[p]) continue;
    let L = 0;
    for (let a = 0; a < 3; a++) { const d = cur.cleaned[3 * j + a] - cur.cleaned[3 * p + a]; L += d * d; }
    L = Math.sqrt(L);
    len[j] = Number.isNaN(len[j]) || Math.abs(L - len[j]) > 0.005 ? L : len[j] + 0.1 * (L - len[j]);
  }
  cur.len = Float32Array.from(len);
}

function predict(cur, dt, out) {
  const P = cur.cleaned, V = cur.velocity;
  if (!V || cur.model === wire.models.hold) { out.set(P); return; }
  if (cur.model === wire.models.joint_cv) {
    for (let k = 0; k < P.length; k++) out[k] = P[k] + V[k] * dt;
    return;
  }
  for (const j of order) {
    const p = parents[j];
    if (p < 0) {
      for (let a = 0; a < 3; a++) out[3 * j + a] = P[3 * j + a] + V[3 * j + a] * dt;
      continue;
    }
    let L = 0, n = 0;
    const b = [0, 0, 0];
    for (let a = 0; a < 3; a++) {
      const d = P[3 * j + a] - P[3 * p + a];
      L += d * d;
      b[a] = d + V[3 * j + a] * dt;
      n += b[a] * b[a];
    }
    const want = cur.len && !Number.isNaN(cur.len[j]) ? cur.len[j] * cur.len[j] : L;
    const s = n > 1e-18 ? Math.sqrt(want / n) : 1;
    for (let a = 0; a < 3; a++) out[3 * j + a] = out[3 * p + a] + b[a] * s;
  }
}

// Decoding and prediction as the page runs them, for the golden-vector test (tests/golden).
window.skelfixWire = { decode, predict, trackLengths };

let layout = 'overlay';
document.getElementById('layout').addEventListener('change', (e) => { layout = e.target.value; });

function onFrame(frame) {
  const now = performance.now() / 1000;
  observeClock(frame.t, now);
  const live = new Set();
  for (const body of frame.bodies) {
    let sk = skeletons.get(body.number);
    if (!sk) { sk = makeSkeleton(body.J); skeletons.set(body.number, sk); }
    if (body.raw) { sk.raw = body.raw; sk.packed = body.packed; }
    sk.cur = { t: frame.t, ...body };
    if (body.model === wire.models.bone_cv) trackLengths(sk, sk.cur);
    sk.seen = now;
    live.add(body.number);
  }
  for (const [num, sk] of skeletons) {
    if (!live.has(num) && now - sk.seen > 1.0) { world.remove(sk.group); skeletons.delete(num); }
  }
  stats.framesIn += 1;
  stats.bodies = frame.bodies.length;
  stats.lastSeq = frame.seq;
}

function drawSkeleton(sk, now) {
  const cur = sk.cur;
  if (!cur || !sk.raw) return;
  // Render time on the stream's clock, at most MAX_PREDICT_S past the frame; in a headset
  // with the calibration locked, the camera's measured latency further: the wearer's body is
  // drawn where it is now, not where the camera saw it.
  const streamNow = now + clock.offset + cameraLead();
  const dt = Math.min(Math.max(streamNow - cur.t, 0), MAX_PREDICT_S + cameraLead());
  sk.lastDt = dt;
  const shiftRaw = layout === 'side' ? -1.0 : 0.0;
  const positions = sk.lines.geometry.attributes.position.array;
  const rawPositions = sk.rawLines.geometry.attributes.position.array;
  const P = sk.rendered || (sk.rendered = new Float32Array(cur.J * 3));
  predict(cur, dt, P);
  for (let j = 0; j < cur.J; j++) {
    const packed = sk.packed[j];
    const m = sk.joints[j];
    m.visible = cur.cleanOk[j] === 0;
    m.position.set(P[3 * j], P[3 * j + 1], P[3 * j + 2]);
    m.material.color.setHex(jointColour(packed));
    const r = sk.rawJoints[j];
    r.visible = layout !== 'clean' && ((packed >> wire.packed.raw_missing_bit) & 1) === 0;
    r.position.set(sk.raw[3 * j] + shiftRaw, sk.raw[3 * j + 1], sk.raw[3 * j + 2]);
  }
  bones.forEach(([p, c], i) => {
    for (let a = 0; a < 3; a++) {
      positions[6 * i + a] = P[3 * p + a];
      positions[6 * i + 3 + a] = P[3 * c + a];
      rawPositions[6 * i + a] = sk.raw[3 * p + a] + (a === 0 ? shiftRaw : 0);
      rawPositions[6 * i + 3 + a] = sk.raw[3 * c + a] + (a === 0 ? shiftRaw : 0);
    }
  });
  sk.lines.geometry.attributes.position.needsUpdate = true;
  sk.rawLines.geometry.attributes.position.needsUpdate = true;
  sk.rawLines.visible = layout !== 'clean';
  if (window.skelfixRecord) {
    window.skelfixRecord.push({ t: streamNow, dt, ok: Array.from(cur.cleanOk), positions: Array.from(P) });
  }
}

let serverStats = null;
let lastDrawCount = 0;
let lastFpsTime = performance.now();
let drawFps = 0;
function updateHud() {
  const el = document.getElementById('figures');
  const s = serverStats || {};
  const fmt = (v, d = 1) => (v === null || v === undefined ? '–' : Number(v).toFixed(d));
  el.textContent = `frames in   ${fmt(s.fps_in)} /s\nsent        ${fmt(s.fps_out)} /s\n`
    + `drawn       ${fmt(drawFps)} /s\nlatency p50 ${fmt(s.latency_ms_p50, 2)} ms\n`
    + `latency p99 ${fmt(s.latency_ms_p99, 2)} ms\ndrops       ${s.drops ?? '–'}\n`
    + `bodies      ${stats.bodies}\ncamera      ${fmt(s.camera?.height_m, 2)} m, `
    + `tilt ${fmt(s.camera?.tilt_deg)}°\nfloor       ${s.camera?.source ?? '–'}, `
    + `confidence ${fmt(s.camera?.confidence, 2)}`
    + `\nheadset     ${calibrationWords()}`
    + Object.entries(s.sources || {}).map(([name, c]) => `\nsource ${name}`
      + (c.state ? ` (${c.state})` : '')
      + `\n  ${fmt(c.rate_hz)} /s, dropped ${c.dropped}`
      + (c.capture_to_clean_ms ? `, capture→clean p50 ${fmt(c.capture_to_clean_ms.p50)} ms, `
        + `p99 ${fmt(c.capture_to_clean_ms.p99)} ms` : '')).join('');
}

function cameraLead() {
  const c = calibration;
  if (!renderer.xr.isPresenting || !c || c.state !== 'locked' || !(c.latency_ms > 0)) return 0;
  return Math.min(c.latency_ms / 1000, MAX_LATENCY_S);
}

function calibrationWords() {
  const c = calibration;
  if (!c) return '–';
  if (c.state !== 'locked') return `${c.state}: ${c.why}`;
  return `locked on body ${c.wearer || '?'}, residual ${(c.rms_m * 100).toFixed(1)} cm, `
    + `camera latency ${c.latency_ms} ms`;
}

// The headset's pose to the server (the wire's kind 2: its layout from config.wire.headset),
// at most every 1/60 s, stamped with the XR frame's own clock.
let socket = null;
let lastPoseSent = -Infinity;
function sendHeadset(xrFrame, timeMs) {
  const h = wire && wire.headset;
  if (!h || !socket || socket.readyState !== WebSocket.OPEN) return null;
  const ref = renderer.xr.getReferenceSpace();
  const pose = xrFrame.getViewerPose(ref);
  if (!pose) return null;
  const t = (xrFrame.predictedDisplayTime ?? timeMs) / 1000;
  if (t - lastPoseSent < 1 / 60) return pose;
  lastPoseSent = t;
  const devices = [[h.devices.headset, pose.transform]];
  for (const src of xrFrame.session.inputSources) {
    if (!src.gripSpace || !(src.handedness in h.devices) || devices.length >= 3) continue;
    const p = xrFrame.getPose(src.gripSpace, ref);
    if (p) devices.push([h.devices[src.handedness], p.transform]);
  }
  const buf = new ArrayBuffer(h.size + h.pose_size * devices.length);
  const dv = new DataView(buf);
  dv.setUint8(0, wire.magic);
  dv.setUint8(1, wire.version);
  dv.setUint8(wire.header.kind, h.kind);
  dv.setUint8(h.poses, devices.length);
  dv.setFloat64(h.t, t, true);
  devices.forEach(([device, tr], i) => {
    const o = h.size + i * h.pose_size;
    dv.setUint8(o + h.pose.device, device);
    const { x, y, z } = tr.position;
    [x, y, z].forEach((v, k) => dv.setFloat32(o + h.pose.x + 4 * k, v, true));
    const q = tr.orientation;
    [q.x, q.y, q.z, q.w].forEach((v, k) => dv.setFloat32(o + h.pose.qx + 4 * k, v, true));
  });
  socket.send(buf);
  window.skelfixXR.posesSent += 1;
  return pose;
}

function sendCalibration(cmd) {
  if (socket && socket.readyState === WebSocket.OPEN) {
    socket.send(JSON.stringify({ type: 'calibration', ...cmd }));
  }
}

// A recenter (the reference space reset) tells the server to start the fit again.
renderer.xr.addEventListener('sessionstart', () => {
  lastPoseSent = -Infinity;
  renderer.xr.getReferenceSpace().addEventListener('reset', () => {
    window.skelfixXR.resets += 1;
    sendCalibration({ action: 'reset' });
  });
});

// Nudges by hand: [ and ] turn by a degree, the arrows and PageUp/PageDown move by a
// centimetre, Backspace forgets the calibration; in XR the left stick turns, the right moves.
const NUDGE_KEYS = { '[': { yaw_deg: -1 }, ']': { yaw_deg: 1 },
  ArrowLeft: { move: [-0.01, 0, 0] }, ArrowRight: { move: [0.01, 0, 0] },
  ArrowUp: { move: [0, 0, -0.01] }, ArrowDown: { move: [0, 0, 0.01] },
  PageUp: { move: [0, 0.01, 0] }, PageDown: { move: [0, -0.01, 0] } };
window.addEventListener('keydown', (e) => {
  if (e.key === 'Backspace') sendCalibration({ action: 'clear' });
  else if (NUDGE_KEYS[e.key]) sendCalibration({ action: 'nudge', ...NUDGE_KEYS[e.key] });
});
let lastStickNudge = 0;
function stickNudges(xrFrame, timeMs) {
  if (timeMs - lastStickNudge < 250) return;
  for (const src of xrFrame.session.inputSources) {
    const axes = src.gamepad?.axes;
    if (!axes || axes.length < 4) continue;
    const [x, y] = [axes[2], axes[3]];
    if (Math.abs(x) < 0.6 && Math.abs(y) < 0.6) continue;
    lastStickNudge = timeMs;
    if (src.handedness === 'left') sendCalibration({ action: 'nudge', yaw_deg: Math.sign(x) });
    else sendCalibration({ action: 'nudge', move: [0.01 * Math.sign(x) * (Math.abs(x) >= 0.6),
      0, 0.01 * Math.sign(y) * (Math.abs(y) >= 0.6)] });
  }
}

function placeWorld() {
  const c = calibration;
  if (renderer.xr.isPresenting && c && c.state === 'locked' && c.matrix) world.matrix.fromArray(c.matrix);
  else world.matrix.identity();
  world.matrixWorldNeedsUpdate = true;
}

function connect() {
  const proto = location.protocol === 'https:' ? 'wss' : 'ws';
  const ws = new WebSocket(`${proto}://${location.host}/ws`);
  socket = ws;
  ws.binaryType = 'arraybuffer';
  ws.onmessage = (ev) => {
    if (typeof ev.data === 'string') {
      const msg = JSON.parse(ev.data);
      if (msg.type === 'config') {
        useWire(msg.wire);
        bones = msg.bones;
        useBones(msg.bones, msg.joints.length);
        placeCamera(msg.camera);
        loadRoom(msg.room);
        calibration = msg.calibration || null;
        headJoint = msg.joints.indexOf('Head');
        const sel = document.getElementById('method');
        sel.innerHTML = '';
        for (const m of msg.methods) {
          const o = document.createElement('option');
          o.value = m; o.textContent = m; o.selected = m === msg.method;
          sel.appendChild(o);
        }
        sel.onchange = () => ws.send(JSON.stringify({ type: 'method', name: sel.value }));
      } else if (msg.type === 'stats') {
        serverStats = msg;
        if (msg.camera) placeCamera({ ...msg.camera, fov_deg: [70.6, 60] });
        if (msg.calibration) calibration = msg.calibration;
      }
      return;
    }
    stats.bytes += ev.data.byteLength;
    const frame = decode(ev.data);
    if (frame) onFrame(frame);
  };
  ws.onclose = () => { document.getElementById('figures').textContent = 'disconnected, retrying…';
    setTimeout(connect, 1000); };
}
connect();

renderer.setAnimationLoop((timeMs, xrFrame) => {
  const now = performance.now() / 1000;
  let pose = null;
  if (xrFrame) {
    pose = sendHeadset(xrFrame, timeMs);
    stickNudges(xrFrame, timeMs);
  }
  placeWorld();
  for (const sk of skeletons.values()) drawSkeleton(sk, now);
  if (xrFrame) xrFrameDone(pose);
  renderer.render(scene, view);
  stats.framesDrawn += 1;
  const t = performance.now();
  if (t - lastFpsTime > 1000) {
    drawFps = (stats.framesDrawn - lastDrawCount) * 1000 / (t - lastFpsTime);
    lastDrawCount = stats.framesDrawn;
    lastFpsTime = t;
    updateHud();
  }
});

// What an XR frame drew, for a test in an emulated headset: both eyes, the prediction, and
// where the wearer's head was drawn against the headset's pose in the same frame.
function xrFrameDone(pose) {
  const x = window.skelfixXR;
  x.frames += 1;
  if (pose && pose.views.length === 2) x.twoEyes += 1;
  const drawn = [...skeletons.values()].filter((sk) => sk.cur);
  if (drawn.length && drawn.every((sk) => sk.lastDt > 0)) x.predicted += 1;  // between frames
  const c = calibration;
  const locked = c && c.state === 'locked' && c.matrix;
  if (!locked || !pose || headJoint < 0) return;
  const sk = skeletons.get(Number(c.wearer));
  if (!sk || !sk.joints[headJoint].visible) return;
  x.calibrated += 1;
  const head = new THREE.Vector3();
  world.updateMatrixWorld(true);
  sk.joints[headJoint].getWorldPosition(head);
  // The same head as the camera's newest frame has it (no prediction), for comparison.
  const atFrame = new Float32Array(sk.cur.J * 3);
  predict(sk.cur, 0, atFrame);
  const seen = new THREE.Vector3().fromArray(atFrame, 3 * headJoint).applyMatrix4(world.matrixWorld);
  const p = pose.transform.position, q = pose.transform.orientation;
  x.last = { head: [head.x, head.y, head.z], headset: [p.x, p.y, p.z], quat: [q.x, q.y, q.z, q.w],
    locks: c.locks, dt: sk.lastDt, atFrame: [seen.x, seen.y, seen.z] };
  if (sk.rawJoints[headJoint].visible) {
    const raw = sk.rawJoints[headJoint].getWorldPosition(new THREE.Vector3());
    x.last.rawHead = [raw.x, raw.y, raw.z];
  }
}

window.addEventListener('resize', () => {
  view.aspect = window.innerWidth / window.innerHeight;
  view.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});
