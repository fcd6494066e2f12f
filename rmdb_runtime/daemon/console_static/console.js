// The rmdb operator console: the robot from the daemon's URDF moving with the state stream,
// people in a top view, the transcript, tick and driver health, and the operator's controls.
// Every request carries the token (header or query); see rmdb_runtime/daemon/console.py.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import URDFLoader from '/static/vendor/urdf-loader/src/URDFLoader.js';

const TRANSCRIPT_MAX = 60;
const TOP_VIEW_M = 3.0;          // the top view spans this many metres in front of the robot
const RENDER_DUTY = 0.5;         // rendering takes at most this share of the page's time: clicks stay prompt
const RENDER_MAX_HZ = 30;        // the stream's joints rate (console.rate_hz): more frames show nothing new

const query = new URLSearchParams(location.search);
const token = query.get('token') || sessionStorage.getItem('rmdbToken') || '';
sessionStorage.setItem('rmdbToken', token);
if (query.has('token')) history.replaceState(null, '', location.pathname);   // keep it out of the URL bar

// what the page saw, for the operator's eyes and the browser tests
const state = window.rmdb = {
  robotLoaded: false, wsOpen: false, closes: [], counts: {}, last: {}, names: [], commanded: null,
  holding: false, jointsReceived: 0, maxGapMs: 0, lastJointsMs: null, clicks: [], replies: [],
};

const $ = (id) => document.getElementById(id);

async function command(cmd, args = {}) {
  const response = await fetch('/api/command', {
    method: 'POST', headers: { 'Content-Type': 'application/json', 'X-RMDB-Token': token },
    body: JSON.stringify({ cmd, args }),
  });
  const reply = await response.json();
  state.replies.push({ cmd, reply });
  $('reply').textContent = `${cmd}: ` + (reply.ok ? JSON.stringify(reply.result) : `${reply.error.code}: ${reply.error.message}`);
  $('reply').className = 'panel mono ' + (reply.ok ? 'ok' : 'bad');
  return reply;
}

// ---- 3D view -------------------------------------------------------------------------------
// Rendered on demand, never in a free-running requestAnimationFrame loop: a frame only when a
// new state (or a camera move, a resize) changed what is shown, at most RENDER_MAX_HZ (the
// stream's rate), none while the tab is hidden. A software renderer (SwiftShader on the robot's
// PC) otherwise takes the cores the daemon ticks on.
const canvas = $('robot3d');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, powerPreference: 'low-power' });
renderer.setPixelRatio(1);            // one pixel per CSS pixel: a HiDPI screen costs no more
renderer.shadowMap.enabled = false;
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x30343c);
const camera = new THREE.PerspectiveCamera(40, 1, 0.05, 20);
camera.position.set(2.1, 1.25, 1.2);
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0.7, 0);
controls.update();
scene.add(new THREE.HemisphereLight(0xffffff, 0x444455, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(2, 3, 2);
scene.add(sun);
scene.add(new THREE.GridHelper(2, 20, 0x556, 0x445));
let robot = null;
let lastRenderMs = -Infinity;
let frameRequested = false;   // a requestAnimationFrame callback is pending
let timerPending = false;     // a render waits out the rate cap

// Lambert (diffuse only) instead of the loader's Phong: no specular term per pixel
function cheapMaterials(root) {
  root.traverse((node) => {
    if (!node.isMesh) return;
    const old = node.material;
    node.material = new THREE.MeshLambertMaterial({ color: old.color, transparent: old.transparent, opacity: old.opacity });
    old.dispose();
    node.castShadow = false; node.receiveShadow = false;
  });
}

new URDFLoader().load(`/robot.urdf?token=${encodeURIComponent(token)}`, (urdf) => {
  robot = urdf;
  robot.rotation.x = -Math.PI / 2;    // URDF base_link is z-up (REP-103), three.js is y-up
  robot.position.y = 0.45;            // the pelvis at a seat's height above the grid
  cheapMaterials(robot);
  scene.add(robot);
  state.robotLoaded = true;
  state.urdfJoints = Object.keys(robot.joints).filter((n) => robot.joints[n].jointType === 'revolute');
  state.modelAngle = (name) => robot.joints[name].angle;   // what the 3D model shows
  requestRender();
});

function resize() {
  const { clientWidth: w, clientHeight: h } = canvas;
  if (w > 0 && h > 0 && (canvas.width !== w || canvas.height !== h)) {
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }
}
function render() {
  resize();
  const t0 = performance.now();
  renderer.render(scene, camera);
  state.frames = (state.frames || 0) + 1;
  state.renderMs = performance.now() - t0;
  lastRenderMs = performance.now();
}
// the tests (and a screenshot tool) read the canvas' pixels in the same task as a render
state.renderNow = render;

function requestRender() {
  if (frameRequested || timerPending || document.hidden) return;   // shown again: visibilitychange
  // at most RENDER_MAX_HZ; a slow (software) renderer also leaves (1 - RENDER_DUTY) of the time idle
  const gapMs = Math.max(1000 / RENDER_MAX_HZ, (state.renderMs || 0) * (1 / RENDER_DUTY - 1));
  const waitMs = lastRenderMs + gapMs - performance.now();
  if (waitMs > 1) {
    timerPending = true;
    setTimeout(() => { timerPending = false; requestRender(); }, waitMs);
    return;
  }
  frameRequested = true;
  requestAnimationFrame(() => { frameRequested = false; if (!document.hidden) render(); });
}
controls.addEventListener('change', requestRender);
new ResizeObserver(requestRender).observe(canvas);
document.addEventListener('visibilitychange', () => { state.hiddenChanges = (state.hiddenChanges || 0) + 1; requestRender(); });

// ---- the stream ----------------------------------------------------------------------------
const on = {
  joints(d) {
    const now = performance.now();
    if (state.lastJointsMs !== null) state.maxGapMs = Math.max(state.maxGapMs, now - state.lastJointsMs);
    state.lastJointsMs = now;
    state.jointsReceived += 1;
    state.names = d.names; state.commanded = d.commanded; state.holding = d.holding;
    setText('hold', 'HOLDING' + (d.hold_reason ? `: ${d.hold_reason}` : ''));
    if ($('hold').hidden === d.holding) $('hold').hidden = !d.holding;
    if (robot) {   // setJointValue says whether the value changed: a still robot costs no render
      let moved = false;
      d.names.forEach((name, i) => {
        if (name in robot.joints && robot.joints[name].setJointValue(d.commanded[i])) moved = true;
      });
      if (moved) requestRender();
    }
  },
  ticks(d) {
    setText('ticks', String(d.ticks)); setText('missed', String(d.missed));
    setText('late50', `${d.lateness_ms.p50.toFixed(2)} ms`);
    setText('late99', `${d.lateness_ms.p99.toFixed(2)} / ${d.lateness_ms.max.toFixed(1)} ms`);
  },
  driver(d) {
    setText('driver', `${d.backend} ${d.state}`);
    $('driver').className = d.faulted ? 'bad' : 'ok';
    setText('drverr', `${d.errors} (${d.reconnects} reconnects)`);
  },
  gestures(d) {
    const playing = Object.entries(d.layers).filter(([, l]) => l.gesture)
      .map(([layer, l]) => `${layer}: ${l.gesture} ${Math.round(100 * (l.progress || 0))}%`);
    setText('playing', playing.join(', ') || '-');
  },
  people(d) { drawTop(d); },
  utterance(d) { addLine(`${d.speaker || '?'}: “${d.sentence}”`, ''); },
  rule(d) {
    const score = typeof d.score === 'number' ? d.score.toFixed(2) : d.score;
    addLine(`→ ${d.rule} (score ${score})${d.sentence ? `: “${d.sentence}”` : ''} ${d.emotion || ''} ${(d.gestures || []).map((g) => g.name).join(' ')}`, 'rule');
  },
};

// a DOM write only when the text changes: an unchanged panel costs no style, layout or paint
function setText(id, text) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
}

function addLine(text, cls) {
  const li = document.createElement('li');
  li.textContent = text; li.className = cls;
  const list = $('transcript');
  list.prepend(li);
  while (list.children.length > TRANSCRIPT_MAX) list.lastChild.remove();
}

function drawTop(d) {
  const c = $('top'), g = c.getContext('2d');
  const s = c.height / TOP_VIEW_M, cx = c.width / 2, base = c.height - 10;
  g.clearRect(0, 0, c.width, c.height);
  g.fillStyle = '#8ab'; g.beginPath(); g.arc(cx, base, 8, 0, 2 * Math.PI); g.fill();   // the robot, facing up
  g.strokeStyle = '#8ab'; g.beginPath(); g.moveTo(cx, base); g.lineTo(cx, base - 16); g.stroke();
  for (const p of d.people) {
    const [x, , z] = p.position_m;                   // robot frame: x left, z forward
    const px = cx - x * s, py = base - z * s;
    const speaking = p.id === d.speaker || p.id === d.last_speaker;
    g.fillStyle = speaking ? '#fc6' : '#ccd';
    g.beginPath(); g.arc(px, py, speaking ? 9 : 7, 0, 2 * Math.PI); g.fill();
    g.fillStyle = '#dde'; g.fillText(p.id + (p.id === d.speaker ? ' (speaking)' : ''), px + 11, py + 4);
  }
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.onopen = () => { state.wsOpen = true; $('link').textContent = 'stream: live'; $('link').className = 'ok'; };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if ($('freeze').checked) return;
    state.counts[msg.topic] = (state.counts[msg.topic] || 0) + 1;
    state.last[msg.topic] = msg.data;
    if (on[msg.topic]) on[msg.topic](msg.data);
  };
  ws.onclose = (ev) => {
    state.wsOpen = false; state.closes.push({ code: ev.code, reason: ev.reason, at_ms: performance.now() });
    $('link').textContent = `stream: closed (${ev.code}); reconnecting`; $('link').className = 'bad';
    setTimeout(connect, 1000);
  };
}
connect();

// ---- controls ------------------------------------------------------------------------------
let gestureInfo = {};
async function loadGestures() {
  const reply = await command('gestures');
  if (!reply.ok) return;
  gestureInfo = Object.fromEntries(reply.result.gestures.map((g) => [g.name, g]));
  $('gesture').innerHTML = '';
  for (const name of Object.keys(gestureInfo).sort()) $('gesture').add(new Option(name, name));
  showParams();
  state.gesturesLoaded = true;
}
function showParams() {
  const g = gestureInfo[$('gesture').value];
  const box = $('params');
  box.innerHTML = '';
  for (const [key, p] of Object.entries(g ? g.parameters : {})) {
    const label = document.createElement('label');
    label.textContent = `${key} [${p.min} .. ${p.max}] `;
    const input = document.createElement('input');
    input.type = 'number'; input.step = p.integer ? '1' : 'any'; input.min = p.min; input.max = p.max;
    input.value = p.default; input.dataset.param = key;
    label.append(input); box.append(label);
  }
}
$('gesture').addEventListener('change', showParams);
$('play').addEventListener('click', () => {
  state.clicks.push({ what: 'gesture', epoch_ms: performance.timeOrigin + performance.now() });
  const params = {};
  for (const input of $('params').querySelectorAll('input')) params[input.dataset.param] = Number(input.value);
  command('gesture', { name: $('gesture').value, params });
});
$('say').addEventListener('click', () => command('say', { sentence: $('sentence').value, emotion: $('emotion').value }));
$('hear').addEventListener('click', () => {
  const at = $('where').value.split(',').map(Number);
  command('hear', { sentence: $('heard').value, speaker: $('who').value, speaker_at: at, wait: false });
});
// stop: one click (or Esc), sent at once whatever else is pending; retried until the daemon says so
async function stop() {
  state.clicks.push({ what: 'stop', epoch_ms: performance.timeOrigin + performance.now() });
  for (let attempt = 0; attempt < 5; attempt += 1) {
    try { if ((await command('stop')).ok) return; } catch (err) { $('reply').textContent = `stop: ${err}`; }
  }
}
$('stop').addEventListener('click', stop);
document.addEventListener('keydown', (ev) => { if (ev.key === 'Escape') stop(); });
$('resume').addEventListener('click', () => command('resume'));
loadGestures();
