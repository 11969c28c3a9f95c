// The catheter console's page: three views of one three.js scene (front and side orthographic
// projections as a biplane C-arm shows them, and a 3D view to orbit), and the panels.
// Data arrive over the websocket: one 'scene' message, then a 'state' snapshot at the node's rate.
// A control is sent only by a click on its button; nothing here moves the catheter by itself.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const COLOURS = {};   // filled from the scene message (the node's catheter_console.views colours)
const $ = (id) => document.getElementById(id);
const world = new THREE.Scene();
const views = {};
let socket = null;
let sceneInfo = null;
let renderQueued = false;
const dynamic = { catheter: null, tip: null, contacts: [], targets: {} };

function vec(p) { return new THREE.Vector3(p[0], p[1], p[2]); }

function basic(colour, opacity = 1) {
  return new THREE.MeshBasicMaterial({ color: new THREE.Color(colour), transparent: opacity < 1, opacity,
                                       depthWrite: opacity >= 1 });
}

// A lumen along a centreline [[x, y, z, r], ...]: a ring of `sides` vertices at each point, at that
// point's radius, square to the mean of the two segments' directions and turned along the curve without
// twist (the last ring's normal projected onto the next), so that the quads between rings do not twist.
function frames(rows) {
  const points = rows.map(vec);
  const n = points.length;
  const tangents = points.map((p, i) => points[Math.min(i + 1, n - 1)].clone().sub(points[Math.max(i - 1, 0)]).normalize());
  const first = tangents[0];
  let normal = Math.abs(first.z) < 0.9 ? new THREE.Vector3(0, 0, 1) : new THREE.Vector3(1, 0, 0);
  normal.sub(first.clone().multiplyScalar(normal.dot(first))).normalize();
  return points.map((p, i) => {
    const t = tangents[i];
    const projected = normal.clone().sub(t.clone().multiplyScalar(normal.dot(t)));
    if (projected.lengthSq() > 1e-12) normal = projected.normalize();
    return { point: p, radius: rows[i][3], tangent: t, normal, binormal: t.clone().cross(normal) };
  });
}

function tube(rows, material, sides = 32) {
  const rings = frames(rows);
  const positions = [];
  const index = [];
  rings.forEach((f, i) => {
    for (let j = 0; j < sides; j += 1) {
      const a = (2 * Math.PI * j) / sides;
      const p = f.point.clone().addScaledVector(f.normal, f.radius * Math.cos(a)).addScaledVector(f.binormal, f.radius * Math.sin(a));
      positions.push(p.x, p.y, p.z);
      if (i > 0) {
        const k = i * sides + j, next = i * sides + ((j + 1) % sides);
        index.push(k - sides, next - sides, k, next - sides, next, k);
      }
    }
  });
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(positions, 3));
  geometry.setIndex(index);
  return new THREE.Mesh(geometry, material);
}

// A graft's stent rings: a line loop square to its centreline every `spacing` m, and at both ends.
function stentRings(rows, material, spacing, sides = 48) {
  const rings = frames(rows);
  const group = new THREE.Group();
  let since = Infinity;
  rings.forEach((f, i) => {
    if (i > 0) since += f.point.distanceTo(rings[i - 1].point);
    if (since < spacing && i < rings.length - 1) return;
    since = 0;
    const loop = [];
    for (let j = 0; j < sides; j += 1) {
      const a = (2 * Math.PI * j) / sides;
      loop.push(f.point.clone().addScaledVector(f.normal, f.radius * Math.cos(a)).addScaledVector(f.binormal, f.radius * Math.sin(a)));
    }
    group.add(new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(loop), material));
  });
  return group;
}

function sphere(position, radius, colour) {
  const mesh = new THREE.Mesh(new THREE.SphereGeometry(radius, 16, 12), basic(colour));
  mesh.position.copy(vec(position));
  return mesh;
}

function makeView(name, canvas, aspect, info) {
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(canvas.clientWidth, canvas.clientHeight, false);
  renderer.setClearColor(new THREE.Color(COLOURS.background));
  let camera;
  const centre = vec(info.centre);
  if (name === '3d') {
    camera = new THREE.PerspectiveCamera(40, canvas.clientWidth / canvas.clientHeight, 0.001, 20);
    const h = info.half_height;
    camera.up.copy(vec(info.up));   // the patient upright, whatever the access (the front view's axes)
    camera.position.copy(centre.clone().addScaledVector(vec(info.right), 1.6 * h)
      .addScaledVector(vec(info.towards), -2.4 * h).addScaledVector(vec(info.up), 1.0 * h));
    camera.lookAt(centre);
    const controls = new OrbitControls(camera, canvas);
    controls.target.copy(centre);
    controls.update();
    controls.addEventListener('change', queueRender);
  } else {
    const h = info.half_height, w = h * aspect;
    camera = new THREE.OrthographicCamera(-w, w, h, -h, 0.001, 20);
    camera.up.copy(vec(info.up));
    camera.position.copy(centre.clone().sub(vec(info.towards).multiplyScalar(2.0)));
    camera.lookAt(centre);
  }
  views[name] = { renderer, camera };
}

function buildScene(message) {
  sceneInfo = message;
  window.consoleScene = message;
  Object.assign(COLOURS, message.colours);
  const s = message.scene;
  $('scene_name').textContent = `scene ${s.name}`;
  $('keymap').textContent = message.keymap;
  const lumen = basic(COLOURS.lumen, COLOURS.lumen_opacity);
  lumen.side = THREE.DoubleSide;
  for (const v of [...s.vessels, ...s.branches]) world.add(tube(v.centreline, lumen));
  const graft = basic(COLOURS.graft, COLOURS.graft_opacity);
  graft.side = THREE.DoubleSide;
  const stent = new THREE.LineBasicMaterial({ color: new THREE.Color(COLOURS.graft), transparent: true, opacity: 0.6 });
  // over every wall (drawn last, no depth test): a fenestration is where the catheter must go through
  const fenestration = new THREE.MeshBasicMaterial({ color: new THREE.Color(COLOURS.fenestration), transparent: true,
                                                     opacity: 1, depthTest: false, depthWrite: false });
  for (const g of s.grafts) {
    world.add(tube(g.centreline, graft));
    world.add(stentRings(g.centreline, stent, COLOURS.graft_ring_spacing));
    for (const f of g.fenestrations) {
      const ring = new THREE.Mesh(new THREE.TorusGeometry(f.radius, Math.max(0.0006, 0.15 * f.radius), 8, 32), fenestration);
      ring.position.copy(vec(f.centre));
      ring.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), vec(f.normal).normalize());
      ring.renderOrder = 2;
      world.add(ring);
    }
  }
  for (const r of s.rings) {
    const torus = new THREE.Mesh(new THREE.TorusGeometry((r.inner_radius + r.outer_radius) / 2,
                                                         (r.outer_radius - r.inner_radius) / 2, 12, 48), lumen);
    torus.position.copy(vec(r.center));
    torus.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), vec(r.normal).normalize());
    world.add(torus);
  }
  for (const t of s.targets) {
    dynamic.targets[t.name] = sphere(t.position, 0.003, COLOURS.target);
    world.add(dynamic.targets[t.name]);
  }
  for (const name of ['front', 'side']) makeView(name, $(`view_${name}`), message.aspect, message.views[name]);
  makeView('3d', $('view_3d'), message.aspect, message.views.front);
  buildTargets(message.targets, s.targets.map((t) => t.name));
  queueRender();
}

function buildTargets(goalTargets, allTargets) {
  const body = $('targets').querySelector('tbody');
  body.innerHTML = '';
  for (const name of allTargets) {
    const row = document.createElement('tr');
    row.id = `target_${name}`;
    row.innerHTML = `<td>${name}</td><td class="reached">-</td><td class="after"></td><td class="wall"></td><td></td>`;
    if (goalTargets.includes(name)) {
      const button = document.createElement('button');
      button.id = `cannulate_${name}`;
      button.textContent = 'cannulate';
      button.title = `send navigator_node a cannulate goal for ${name}`;
      button.addEventListener('click', () => send({ control: 'cannulate', target: name }));
      row.lastChild.appendChild(button);
    }
    body.appendChild(row);
  }
}

function queueRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(() => {
    renderQueued = false;
    for (const v of Object.values(views)) v.renderer.render(world, v.camera);
    document.body.dataset.rendered = String(Number(document.body.dataset.rendered || 0) + 1);
  });
}

function replace(key, object) {
  if (dynamic[key]) {
    world.remove(dynamic[key]);
    dynamic[key].geometry.dispose();
  }
  dynamic[key] = object;
  if (object) world.add(object);
}

function drawCatheter(catheter) {
  const points = catheter.points.map(vec);
  if (points.length >= 2) {
    const curve = new THREE.CatmullRomCurve3(points, false, 'centripetal');
    const material = dynamic.catheterMaterial || (dynamic.catheterMaterial = basic(COLOURS.catheter));
    replace('catheter', new THREE.Mesh(new THREE.TubeGeometry(curve, Math.max(16, 4 * points.length),
                                                              0.002, 8, false), material));
  } else {
    replace('catheter', null);
  }
  if (catheter.tip) {
    if (!dynamic.tip) { dynamic.tip = sphere(catheter.tip, 0.0025, COLOURS.tip); world.add(dynamic.tip); }
    dynamic.tip.position.copy(vec(catheter.tip));
    dynamic.tip.visible = true;
  } else if (dynamic.tip) {
    dynamic.tip.visible = false;
  }
}

function drawContacts(contacts) {
  while (dynamic.contacts.length > contacts.length) {
    const m = dynamic.contacts.pop();
    world.remove(m);
    m.material.dispose();
  }
  contacts.forEach((c, i) => {
    if (!dynamic.contacts[i]) { dynamic.contacts[i] = sphere(c.position, 0.002, c.colour); world.add(dynamic.contacts[i]); }
    dynamic.contacts[i].position.copy(vec(c.position));
    dynamic.contacts[i].material.color.set(c.colour);
  });
}

const fmt = (x, digits = 2, unit = '') => (x === null || x === undefined ? '-' : `${Number(x).toFixed(digits)}${unit}`);

function cls(level) { return level === 'ERROR' || level === 'STALE' ? 'state-bad' : level === 'WARN' ? 'state-warn' : 'state-ok'; }

function showForce(force) {
  const full = 1.5 * force.threshold;
  const pct = (x) => `${Math.min(100, 100 * x / full)}%`;
  $('gauge_now').style.width = pct(force.now);
  $('gauge_now').style.background = force.now >= force.threshold ? '#ff3b30' : '#ffb000';
  $('gauge_peak').style.left = pct(force.approach);
  $('gauge_threshold').style.left = pct(force.threshold);
  $('force_text').textContent = `now ${fmt(force.now)} N, this approach ${fmt(force.approach)} N, `
    + `threshold ${fmt(force.threshold)} N`;
  $('force_text').className = force.approach >= force.threshold ? 'state-bad' : '';
}

function showHandle(h) {
  const el = $('handle');
  if (!h) { el.textContent = 'no handle heard yet'; el.className = 'state-warn'; el.dataset.state = 'none'; return; }
  el.dataset.state = h.state;
  el.className = h.fault || h.estop ? 'state-bad' : cls(h.level);
  el.innerHTML = `<b id="handle_state">${h.state}</b> (${h.node}): enabled ${h.enabled ? 'yes' : 'no'}, `
    + `e-stop ${h.estop ? 'YES' : 'no'}, fault ${h.fault ? 'YES' : 'no'}<br><small>${h.message}</small>`;
}

function showTeleop(t, mode) {
  const el = $('teleop');
  if (!t) { el.textContent = `no teleop node heard yet; catheter mode ${mode || '-'}`; el.dataset.deadman = 'none'; return; }
  el.dataset.deadman = String(t.deadman);
  el.innerHTML = `${t.node}: deadman <b class="${t.deadman ? 'state-ok' : ''}">${t.deadman ? 'held' : 'released'}</b>, `
    + `mode ${t.mode || '-'}, speed scale ${fmt(t.speed_scale, 2)}, supervision ${t.supervision}`;
}

function showProgress(p) {
  if (!p) return;
  p.targets.forEach((name, i) => {
    const row = $(`target_${name}`);
    if (!row) return;
    row.dataset.reached = String(p.reached[i]);
    row.querySelector('.reached').textContent = p.reached[i] ? 'yes' : 'no';
    row.querySelector('.reached').className = `reached ${p.reached[i] ? 'state-ok' : ''}`;
    row.querySelector('.after').textContent = p.reached[i] ? fmt(p.reached_after[i], 1) : '';
    row.querySelector('.wall').textContent = p.physical ? fmt(p.max_wall_force[i]) : '';
    const marker = dynamic.targets[name];
    if (marker) marker.material.color.set(p.reached[i] ? COLOURS.target_reached : COLOURS.target);
  });
  const reached = p.reached.filter(Boolean).length;
  $('targets').dataset.reached = String(reached);
}

function showNavigation(n) {
  const el = $('navigation');
  if (!n) { el.textContent = 'no goal'; el.dataset.status = 'none'; return; }
  el.dataset.status = n.status;
  const f = n.feedback;
  let text = `goal <b>${n.target || '(another client\'s)'}</b>: ${n.status}`;
  if (f) {
    text += `<br>phase ${f.phase}, attempt ${f.attempt}, to the ostium ${fmt(1000 * f.distance_to_ostium, 1)} mm, `
      + `past it ${fmt(1000 * f.depth_past_ostium, 1)} mm, heading error ${fmt(f.heading_error * 57.2958, 1)} deg, `
      + `wall ${fmt(f.wall_force)} N (max ${fmt(f.max_wall_force)} N), ${fmt(f.elapsed, 1)} s`;
  }
  if (n.result) text += `<br>result: ${n.result.error_code === 0 ? 'reached' : n.result.error_msg}`;
  el.innerHTML = text;
}

function showDiagnostics(list) {
  const ul = $('diagnostics');
  ul.innerHTML = '';
  let warn = 0, error = 0;
  for (const d of list) {
    if (d.level === 'WARN') warn += 1;
    if (d.level === 'ERROR' || d.level === 'STALE') error += 1;
    const li = document.createElement('li');
    li.className = d.level;
    li.textContent = `${d.level} ${d.name}: ${d.message}`;
    ul.appendChild(li);
  }
  const badge = $('diag_summary');
  badge.textContent = error ? `${error} ERROR` + (warn ? `, ${warn} WARN` : '') : warn ? `${warn} WARN` : 'all OK';
  badge.className = `badge ${error ? 'bad' : warn ? 'warn' : 'ok'}`;
}

// The planning query's verdicts (navigator_node's plan_cannulation), sent when they change. Their words
// come from the planner: set as text, never as HTML.
function showPlanning(p) {
  window.consolePlanning = p;
  const badge = $('planning_status');
  badge.textContent = p.status;
  badge.dataset.status = p.status;
  badge.className = `badge ${p.status === 'planned' ? 'ok' : p.status === 'planning' ? 'warn' : p.status === 'failed' ? 'bad' : ''}`;
  $('planning_message').textContent = p.message;
  const table = $('planning');
  table.dataset.answers = String(p.answers);
  const body = table.querySelector('tbody');
  body.innerHTML = '';
  for (const r of p.rows) {
    const row = document.createElement('tr');
    row.id = `plan_${r.target}_${r.access || 'none'}`;
    row.dataset.reachable = String(r.reachable);
    row.dataset.recommended = String(r.recommended);
    if (r.recommended) row.className = 'recommended';
    const prefix = `${r.target} is out of reach: `;   // the row names the target already
    const why = r.reason.startsWith(prefix) ? r.reason.slice(prefix.length) : r.reason;
    // the way in, or why there is none: one wide column for the long words
    const cells = [r.target, `${r.access || '-'}${r.from_above ? ' (from above)' : ''}`, r.reachable ? 'yes' : 'no',
      r.reachable ? r.way_in : why, r.reachable ? fmt(r.predicted_max_force) : '-',
      r.reachable ? fmt(r.predicted_time, 1) : '-', r.recommended ? '\u2605 recommended' : ''];
    const classes = ['target', 'access', `reachable ${r.reachable ? 'state-ok' : 'state-bad'}`,
      r.reachable ? 'way_in' : 'way_in why', 'force', 'time', 'recommended'];
    cells.forEach((text, i) => {
      const cell = document.createElement('td');
      cell.className = classes[i];
      cell.textContent = text;
      row.appendChild(cell);
    });
    row.title = r.reason || `${r.target}: ${r.way_in}`;
    body.appendChild(row);
  }
}

function showControl(c) {
  const el = $('control_result');
  if (!c) return;
  el.textContent = `${c.control}: ${c.message}`;
  el.className = `result ${c.ok ? 'ok' : 'bad'}`;
}

function onState(s) {
  drawCatheter(s.catheter);
  drawContacts(s.contacts);
  showForce(s.force);
  showHandle(s.handle);
  showTeleop(s.teleop, s.mode);
  showProgress(s.progress);
  showNavigation(s.navigation);
  showDiagnostics(s.diagnostics);
  showControl(s.last_control);
  window.consoleState = s;
  document.body.dataset.seq = String(s.seq);
  document.body.dataset.catheter = s.catheter.source || 'none';
  queueRender();
}

function send(message) {
  if (!socket || socket.readyState !== WebSocket.OPEN) {
    showControl({ control: message.control, ok: false, message: 'not connected: nothing was sent' });
    return;
  }
  socket.send(JSON.stringify(message));
}

function connect() {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  socket = new WebSocket(`${scheme}://${location.host}/ws${location.search}`);
  socket.addEventListener('open', () => {
    $('connection').textContent = 'live'; $('connection').className = 'badge ok';
    // the token is a credential: once in, the cookie carries it, so it leaves the address bar and the history
    if (location.search) history.replaceState(null, '', location.pathname);
  });
  socket.addEventListener('close', () => {
    $('connection').textContent = 'disconnected'; $('connection').className = 'badge bad';
    setTimeout(connect, 1000);
  });
  socket.addEventListener('message', (event) => {
    const message = JSON.parse(event.data);
    if (message.type === 'scene') { if (!sceneInfo) buildScene(message); } else if (message.type === 'state') onState(message);
    else if (message.type === 'planning') showPlanning(message);
  });
}

for (const id of ['estop', 'enable', 'clear_fault', 'home', 'cancel_goal', 'replan']) {
  $(id).addEventListener('click', () => send({ control: id }));
}
connect();
